#!/usr/bin/env bash
# Seeded missions under `--noise datasheet` (URG range error, 2.5 m CEP wandering GPS, ±1°
# heading, 2 % wheel slip): counts outcomes and contacts.
#   scripts/noise-sweep.sh [SEEDS] [WORLDS...]     (default: seeds 1..10, four thesis/doorway worlds)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
seeds="${1:-10}"
shift || true
worlds=("$@")
[ ${#worlds[@]} -gt 0 ] || worlds=(thesis-impossible thesis-complex thesis-simple doorway)
(cd "$root" && cargo build --release --quiet -p rota-host-sim --bin rota-sim)
sim="$root/target/release/rota-sim"
for s in $(seq 1 "$seeds"); do
    for w in "${worlds[@]}"; do
        "$sim" run --world "$root/worlds/$w.toml" --noise datasheet --seed "$s" --json --quiet \
            --max-sim-time 200 | tail -n 1 |
            python3 -c 'import json,sys; d=json.loads(sys.stdin.read()); print(d["outcome"], d["collisions"])'
    done
done | awk '{n[$1]++; c+=$2} END {for (k in n) printf "%s %d\n", k, n[k]; printf "contacts %d\n", c}'

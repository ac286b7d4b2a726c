#!/usr/bin/env bash
# Runs `rota-sim run` on every BARN cylinder world in a folder (default: data/barn, the 11 shipped;
# the full 300 are in the workplace's shared/barn) and counts the outcomes and contacts.
#   scripts/barn.sh [DIR] [PLANNER]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
dir="${1:-$root/data/barn}"
planner="${2:-clearway}"
(cd "$root" && cargo build --release --quiet -p rota-host-sim --bin rota-sim)
sim="$root/target/release/rota-sim"
for f in "$dir"/world_*_cylinders.csv; do
    "$sim" run --world "$f" --bounds -4.5,0,0,14 --start -2,3,1.5708 --goal -2,13 \
        --planner "$planner" --json --quiet --max-sim-time 300 | tail -n 1 |
        python3 -c 'import json,sys; d=json.loads(sys.stdin.read()); print(d["outcome"], d["collisions"])'
done | awk '{n[$1]++; c+=$2} END {for (k in n) printf "%s %d\n", k, n[k]; printf "contacts %d\n", c}'

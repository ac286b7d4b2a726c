#!/usr/bin/env bash
# Regenerates worlds/generated/: 3 seeds of every kind, and walled-in variants (no route) of four
# kinds, with `rota-sim generate`. The same command always writes the same bytes.
#   scripts/generate-worlds.sh
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
(cd "$root" && cargo build --release --quiet -p rota-host-sim --bin rota-sim)
sim="$CARGO_TARGET_DIR/release/rota-sim"
out="$root/worlds/generated"
mkdir -p "$out"
for kind in scatter forest maze longwall corridor office trap empty; do
    for seed in 1 2 3; do
        "$sim" generate --kind "$kind" --seed "$seed" --out "$out/$kind-$seed.toml"
    done
done
for kind in scatter maze office trap; do
    "$sim" generate --kind "$kind" --seed 1 --walled-in --out "$out/$kind-walled-1.toml"
done

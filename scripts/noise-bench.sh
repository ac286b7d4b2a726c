#!/usr/bin/env bash
# Every world in worlds/*.toml and worlds/generated/*.toml over seeds 1..SEEDS under one noise
# model and planner, two missions at a time, up to MAXT (default 900) simulated seconds each (no
# shorter cap by default: contacts late in a mission count). Writes the JSON lines to
# out/noise-bench-NOISE.jsonl and prints a markdown table per world kind, each mission classified
# against its GPS goal, and a one-line overall summary (scripts/noise_bench_table.py).
#   scripts/noise-bench.sh [SEEDS] [NOISE] [PLANNER] [WORLD...]
#   (defaults: 20, datasheet, clearway, all the worlds above; JOBS=2 sets the parallelism,
#   MAXT=900 the simulated seconds per mission)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
seeds="${1:-20}"
noise="${2:-datasheet}"
planner="${3:-clearway}"
shift 3 2>/dev/null || shift $#
worlds=("$@")
if [ ${#worlds[@]} -eq 0 ]; then
    worlds=("$root"/worlds/*.toml "$root"/worlds/generated/*.toml)
fi
jobs="${JOBS:-2}"
maxt="${MAXT:-900}"
case "$maxt" in
    ''|*[!0-9.]*|*.*.*) echo "MAXT must be simulated seconds, got \`$maxt'" >&2; exit 2 ;;
esac
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
(cd "$root" && cargo build --release --quiet -p rota-host-sim --bin rota-sim)
# A private copy, so a rebuild while the bench runs cannot change the firmware under it.
frozen="$(mktemp -d)"
trap 'rm -rf "$frozen"' EXIT
cp "$CARGO_TARGET_DIR/release/rota-sim" "$frozen/rota-sim"
sim="$frozen/rota-sim"
mkdir -p "$root/out"
out="$root/out/noise-bench-$noise.jsonl"
: > "$out"
for w in "${worlds[@]}"; do
    for s in $(seq 1 "$seeds"); do
        printf '%s\t%s\n' "$w" "$s"
    done
done | xargs -P "$jobs" -L 1 sh -c '
    line=$("$0" run --world "$5" --noise "$1" --planner "$2" --seed "$6" \
        --max-sim-time "$4" --json --quiet | tail -n 1)
    # One short append per line, so lines from parallel jobs do not interleave.
    printf "%s\n" "$line" >> "$3"
' "$sim" "$noise" "$planner" "$out" "$maxt"
python3 "$root/scripts/noise_bench_table.py" "$out"

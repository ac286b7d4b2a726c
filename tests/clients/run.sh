#!/usr/bin/env bash
# Real third-party clients against `rota-sim serve`: hokuyolx over TCP (URG) and rsl-comm-py
# on the GP9 pty (docs/scip.md §5, docs/gp9.md §4). Creates a venv, installs the clients from PyPI,
# builds and starts the simulator, runs the Python tests, stops the simulator with SIGTERM and
# checks its summary. Exits non-zero on any failure.
#
#   tests/clients/run.sh            (ROTA_CLIENTS_VENV=DIR to reuse a venv elsewhere)
set -euo pipefail
export PYTHONDONTWRITEBYTECODE=1
root="$(cd "$(dirname "$0")/../.." && pwd)"
here="$root/tests/clients"
venv="${ROTA_CLIENTS_VENV:-$root/target/clients-venv}"
world="$root/worlds/thesis-simple.toml"
# A start pose with a turn in it, so yaw and the beams' directions are really checked.
start="1.25,-0.5,0.6"

if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/pip" install --quiet --disable-pip-version-check \
    hokuyolx==0.9.0 numpy rsl-comm-py==0.1.11 pyserial

(cd "$root" && cargo build --release --quiet -p rota-host-sim --bin rota-sim)
sim="$root/target/release/rota-sim"

work="$(mktemp -d)"
pid=""
cleanup() {
    if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
        kill -TERM "$pid" 2>/dev/null || true
        wait "$pid" 2>/dev/null || true
    fi
    rm -rf "$work"
}
trap cleanup EXIT

"$sim" serve --world "$world" --start "$start" --quiet --duration 600 \
    --urg-tcp 127.0.0.1:0 --gp9-pty "$work/gp9" >"$work/serve.out" 2>"$work/serve.err" &
pid=$!
for _ in $(seq 100); do
    [ "$(wc -l <"$work/serve.out")" -ge 2 ] && break
    kill -0 "$pid" 2>/dev/null || { cat "$work/serve.err" >&2; echo "serve died" >&2; exit 1; }
    sleep 0.1
done
urg_tcp="$(awk '$1 == "urg-tcp" { print $2 }' "$work/serve.out")"
[ -n "$urg_tcp" ] || { echo "serve announced no urg-tcp address" >&2; exit 1; }
echo "serving: $(tr '\n' ';' <"$work/serve.out")"

status=0
ROTA_URG_TCP="$urg_tcp" ROTA_GP9_PTY="$work/gp9" ROTA_WORLD="$world" ROTA_START="$start" \
    "$venv/bin/python" "$here/run_tests.py" || status=1

kill -TERM "$pid"
wait "$pid" || { echo "serve exited with $?" >&2; status=1; }
pid=""
summary="$(tail -n 1 "$work/serve.out")"
echo "serve summary: $summary"
echo "$summary" | "$venv/bin/python" -c '
import json, sys
s = json.loads(sys.stdin.read())
assert s["outcome"] == "running" and s["collisions"] == 0, s
' || status=1
[ -e "$work/gp9" ] && { echo "serve left its gp9 link behind" >&2; status=1; }
exit "$status"

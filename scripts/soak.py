#!/usr/bin/env python3
"""Soak: N seeded missions on the generated worlds with datasheet noise and a random fault mix per
mission, JOBS at a time, each judged as `make noise-bench` judges (scripts/noise_bench_table.py),
written up as markdown.

    scripts/soak.py N [--out FILE] [--jobs J] [--maxt S] [--check]

`make soak` runs 1000 missions into RELIABILITY.md; `make test` runs 40 with --check (exit 1 on
any contact, panic or crash; the write-up goes to out/). Mission i uses world i mod (number of
generated worlds), seed i, and a fault mix drawn from random.Random(i): the same N give the same
missions. Each mission's exact command line is in the write-up for the worst one, and in the JSON
lines file next to the output (FILE with .jsonl)."""

import argparse
import concurrent.futures
import glob
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "scripts"))
from noise_bench_table import classify  # noqa: E402

# (kind, value range or None). Rates are kept where a link still carries most of its data: a URG
# scan is about 1.5 kB, so 2e-4 per byte damages one scan in four.
SERIAL = [
    ("urg-flip", (1e-5, 2e-4)),
    ("gp9-flip", (1e-4, 1e-3)),
    ("urg-drop", (1e-5, 2e-4)),
    ("gp9-drop", (1e-4, 1e-3)),
    ("urg-garbage", (0.005, 0.05)),
    ("gp9-garbage", (0.005, 0.05)),
    ("urg-dup", (0.005, 0.05)),
    ("gp9-dup", (0.005, 0.05)),
    ("urg-delay", (5.0, 60.0)),
    ("gp9-delay", (5.0, 60.0)),
]
WINDOWED = [
    ("urg", None, 0.2, 4.0),
    ("gp9", None, 0.2, 4.0),
    ("urg-reset", None, 0.5, 3.0),
    ("gp9-reset", None, 0.5, 3.0),
    ("nofix", None, 0.5, 4.0),
    ("heading-freeze", None, 1.0, 10.0),
    ("ticks", None, 0.05, 0.5),
    ("gpsfix", (100.0, 1e6), 0.05, 0.5),
    ("overcurrent", None, 0.2, 2.0),
    ("i2t", None, 0.05, 0.2),
    ("latch", None, 0.05, 0.2),
    ("wheel-silent", None, 0.1, 2.0),
    ("frames", (0.01, 0.1), 1.0, 20.0),
    ("safeop", None, 0.1, 2.0),
]


def fault_mix(rng):
    """1 to 4 faults, each in a window somewhere in the first minute."""
    parts = []
    for _ in range(rng.randint(1, 4)):
        if rng.random() < 0.4:
            kind, (lo, hi) = rng.choice(SERIAL)
            start = rng.uniform(1.0, 40.0)
            end = start + rng.uniform(2.0, 20.0)
            value = rng.uniform(lo, hi)
            parts.append(f"{kind}:{start:.2f}-{end:.2f}={value:.6g}")
        else:
            kind, vrange, lo, hi = rng.choice(WINDOWED)
            start = rng.uniform(1.0, 60.0)
            end = start + rng.uniform(lo, hi)
            spec = f"{kind}:{start:.2f}-{end:.2f}"
            if vrange:
                spec += f"={rng.uniform(*vrange):.6g}"
            parts.append(spec)
    return ",".join(parts)


def missions(n):
    worlds = sorted(glob.glob(os.path.join(ROOT, "worlds", "generated", "*.toml")))
    for i in range(n):
        rng = random.Random(i)
        world = worlds[i % len(worlds)]
        yield i, os.path.relpath(world, ROOT), i + 1, fault_mix(rng)


def run_one(sim, maxt, m):
    i, world, seed, faults = m
    cmd = [
        "rota-sim", "run", "--world", world, "--noise", "datasheet", "--seed", str(seed),
        "--faults", faults, "--max-sim-time", str(maxt), "--json", "--quiet",
    ]
    t0 = time.time()
    p = subprocess.run([sim] + cmd[1:], cwd=ROOT, capture_output=True, text=True, timeout=1800)
    wall = time.time() - t0
    rec = {"index": i, "command": " ".join(cmd), "exit": p.returncode, "wall_s": round(wall, 2)}
    try:
        rec.update(json.loads(p.stdout.strip().splitlines()[-1]))
    except (json.JSONDecodeError, IndexError):
        rec["outcome"] = "crash"
        rec["stderr"] = p.stderr[-2000:]
    if p.returncode != 0 or "panicked" in p.stderr:
        rec["panic"] = True
        rec["stderr"] = p.stderr[-2000:]
    return rec


def pct(a, b):
    return f"{100.0 * a / b:.1f} %" if b else "—"


def write_up(recs, args, elapsed):
    n = len(recs)
    cls = [classify(r) if not r.get("panic") else "panic" for r in recs]
    ok = cls.count("ok")
    contacts = [r for r in recs if r.get("collisions", 0) > 0 or r.get("outcome") == "collision"]
    panics = [r for r in recs if r.get("panic")]
    outcomes = {}
    for r in recs:
        outcomes[r.get("outcome", "?")] = outcomes.get(r.get("outcome", "?"), 0) + 1
    total = lambda k: sum(int(r.get(k) or 0) for r in recs)  # noqa: E731
    stopped_s = sum(int(r.get("fault_cycles") or 0) for r in recs) * 0.01

    def badness(r):
        c = classify(r) if not r.get("panic") else "panic"
        return (
            bool(r.get("panic")),
            r.get("collisions", 0) > 0,
            c != "ok",
            float(r.get("sim_time_s") or 0),
        )

    worst = max(recs, key=badness) if recs else None
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
    ).stdout.strip()
    lines = [
        "# Reliability",
        "",
        f"Generated by `scripts/soak.py {n}` (`make soak`) at commit `{commit}`, "
        f"{time.strftime('%Y-%m-%d', time.gmtime())}, {args.jobs} missions at a time, "
        f"{elapsed / 60:.1f} min wall on the 2-core development VM. Every mission: a generated "
        "world (`worlds/generated/`, round robin), `--noise datasheet`, its own seed, and a "
        "random mix of 1–4 faults from `rota-sim run --faults` (serial bit flips, dropped bytes, "
        "garbage, duplicates, delay, cable pulls, device resets, GPS loss, wrong fixes, frozen "
        "heading, wrong ticks, over-current, I²t, timeout latch, a silent wheel, lost frames, "
        f"SAFE-OP), up to {args.maxt:g} simulated seconds. Missions are judged against where "
        "the GPS puts the goal, as `make noise-bench` judges them "
        "(`scripts/noise_bench_table.py`).",
        "",
        "| missions | ok | contacts | panics or crashes | timeouts | faults injected | "
        "stops for data loss | time stopped | resyncs | bad packets dropped | scans dropped | "
        "device resets |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
        f"| {n} | {ok} ({pct(ok, n)}) | **{len(contacts)}** | **{len(panics)}** | "
        f"{outcomes.get('timeout', 0)} | {total('faults_injected')} | "
        f"{total('stops_for_data_loss')} | {stopped_s:.0f} s | {total('resyncs')} | "
        f"{total('bad_packets')} | {total('dropped_scans')} | {total('device_resets')} |",
        "",
        "Outcomes: " + ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items())) + ".",
        "Classes: "
        + ", ".join(f"{k} {cls.count(k)}" for k in sorted(set(cls)))
        + " (`ok`: reached where the GPS goal is reachable, `near_goal` where it is not, a "
        "verdict on a walled-in goal).",
        "",
        "Per fault kind (missions whose mix contained it):",
        "",
        "| fault | missions | ok | contacts |",
        "|---|---|---|---|",
    ]
    kinds = {}
    for r, c in zip(recs, cls):
        cmd = r["command"]
        spec = cmd.split("--faults ", 1)[1].split(" ", 1)[0]
        for k in {p.split(":", 1)[0] for p in spec.split(",")}:
            e = kinds.setdefault(k, [0, 0, 0])
            e[0] += 1
            e[1] += c == "ok"
            e[2] += r.get("collisions", 0) > 0
    for k in sorted(kinds):
        m, o, c = kinds[k]
        lines.append(f"| `{k}` | {m} | {pct(o, m)} | {c} |")
    lines += [
        "",
        "Also on reliability: the fault matrix in CI (`tests/tests/fault_matrix.rs`: every fault "
        "kind alone on the thesis worlds, then all together with datasheet noise, then the base "
        "faults over the EtherCAT bus), the fuzz targets' figures in "
        "[RELIABILITY-fuzz.md](RELIABILITY-fuzz.md), and `rota-sim serve` under hostile clients "
        "(`host-sim/tests/serve_hostile.rs`).",
    ]
    lines += ["", "## The worst mission", ""]
    if worst:
        lines += [
            f"Judged `{classify(worst) if not worst.get('panic') else 'panic'}`, outcome "
            f"`{worst.get('outcome')}` after {worst.get('sim_time_s')} simulated s. Rerun it:",
            "",
            "```sh",
            f"cargo run --release -p rota-host-sim --bin {worst['command']}",
            "```",
        ]
        if worst.get("stderr"):
            lines += ["", "```text", worst["stderr"].strip()[-1500:], "```"]
    lines += [
        "",
        "Not ok, by class (first five commands each):",
        "",
    ]
    for k in sorted(set(cls) - {"ok"}):
        lines.append(f"- `{k}`:")
        lines += [f"  - `{r['command']}`" for r, c in zip(recs, cls) if c == k][:5]
    out = lines
    return "\n".join(out) + "\n", len(contacts), len(panics)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("n", type=int)
    ap.add_argument("--out", default=os.path.join(ROOT, "RELIABILITY.md"))
    ap.add_argument("--jobs", type=int, default=int(os.environ.get("JOBS", "2")))
    ap.add_argument("--maxt", type=float, default=300.0)
    ap.add_argument("--check", action="store_true", help="exit 1 on any contact or panic")
    args = ap.parse_args()
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
    subprocess.run(
        ["cargo", "build", "--release", "--quiet", "-p", "rota-host-sim", "--bin", "rota-sim"],
        cwd=ROOT, check=True,
    )
    # A private copy, so a rebuild while the soak runs cannot change the firmware under it.
    frozen = tempfile.mkdtemp()
    sim = os.path.join(frozen, "rota-sim")
    shutil.copy2(os.path.join(target, "release", "rota-sim"), sim)
    t0 = time.time()
    recs = []
    try:
        with concurrent.futures.ThreadPoolExecutor(max_workers=args.jobs) as ex:
            futs = [ex.submit(run_one, sim, args.maxt, m) for m in missions(args.n)]
            for k, f in enumerate(concurrent.futures.as_completed(futs), 1):
                recs.append(f.result())
                if sys.stderr.isatty():
                    print(f"\r{k}/{args.n}", end="", file=sys.stderr)
    finally:
        shutil.rmtree(frozen, ignore_errors=True)
    recs.sort(key=lambda r: r["index"])
    text, contacts, panics = write_up(recs, args, time.time() - t0)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        f.write(text)
    with open(os.path.splitext(args.out)[0] + ".jsonl", "w") as f:
        for r in recs:
            f.write(json.dumps(r) + "\n")
    print(text.split("\n## ")[0])
    if args.check and (contacts or panics):
        print(f"soak: {contacts} contacts, {panics} panics", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Summarises `rota-sim run --json` lines (scripts/noise-bench.sh) as a markdown table per world
kind. Standard library only.

    scripts/noise_bench_table.py out/noise-bench-datasheet.jsonl

A world's kind is its generated kind (the file name before the first `-`, e.g. `maze-2.toml` ->
`maze`, `maze-walled-1.toml` -> `maze (walled-in)`) for worlds/generated/, and `shipped` or
`shipped (walled-in)` for worlds/*.toml. A world is walled-in (no route exists) if its file name
contains `walled` or it is thesis-impossible.toml. Outcomes are counted by name, so new ones
(`near_goal`, `stuck`, ...) get a count without changes here; `impossible` is split into correct
(walled-in world) and false (a world with a route).
"""
import json
import os
import sys

FIXED = ["reached", "near_goal", "impossible", "stuck", "timeout", "collision"]


def walled_in(path):
    name = os.path.basename(path)
    return "walled" in name or name == "thesis-impossible.toml"


def kind(path):
    name = os.path.basename(path)
    parent = os.path.basename(os.path.dirname(path))
    base = name.split("-")[0].split(".")[0] if parent == "generated" else "shipped"
    return base + (" (walled-in)" if walled_in(path) else "")


def p95(values):
    if not values:
        return None
    v = sorted(values)
    return v[min(len(v) - 1, round(0.95 * (len(v) - 1)))]


def fmt(x, digits=2):
    return "–" if x is None else f"{x:.{digits}f}"


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: noise_bench_table.py FILE.jsonl")
    rows = []
    with open(sys.argv[1]) as f:
        for n, line in enumerate(f, 1):
            line = line.strip()
            if not line:
                continue
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                print(f"line {n}: not JSON, skipped", file=sys.stderr)
    groups = {}
    for r in rows:
        groups.setdefault(kind(r.get("world", "?")), []).append(r)
    others = sorted(
        {r.get("outcome", "?") for r in rows} - set(FIXED)
    )
    head = (
        ["kind", "missions", "reached", "near_goal", "impossible ok", "impossible false",
         "stuck", "timeout", "collision"]
        + others
        + ["contacts", "path ratio mean", "path ratio worst", "pose err max p95 (m)",
           "heading err max p95 (°)", "map quality mean"]
    )
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for k in sorted(groups) + ["all"]:
        g = rows if k == "all" else groups[k]
        count = lambda o: sum(1 for r in g if r.get("outcome") == o)
        imp_ok = sum(1 for r in g if r.get("outcome") == "impossible" and walled_in(r["world"]))
        imp_false = count("impossible") - imp_ok
        ratios = [r["path_ratio"] for r in g if r.get("path_ratio") is not None]
        pose = [r["pose_error_m_max"] for r in g if r.get("pose_error_m_max") is not None]
        head_err = [r["heading_error_deg_max"] for r in g
                    if r.get("heading_error_deg_max") is not None]
        quality = [r["map_quality"] for r in g if r.get("map_quality") is not None]
        contacts = sum(int(r.get("collisions", 0)) for r in g)
        cells = [
            f"**{k}**" if k == "all" else k,
            str(len(g)),
            str(count("reached")),
            str(count("near_goal")),
            str(imp_ok),
            str(imp_false),
            str(count("stuck")),
            str(count("timeout")),
            str(count("collision")),
        ] + [str(count(o)) for o in others] + [
            str(contacts),
            fmt(sum(ratios) / len(ratios) if ratios else None),
            fmt(max(ratios) if ratios else None),
            fmt(p95(pose)),
            fmt(p95(head_err)),
            fmt(sum(quality) / len(quality) if quality else None),
        ]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()

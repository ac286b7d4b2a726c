#!/usr/bin/env python3
"""Collects iai-callgrind's summaries (IAI_CALLGRIND_SAVE_SUMMARY=json) into one file.

Usage: instructions-json.py TARGET_DIR OUT.json

Writes {"stage": instructions} for every benchmark of host-sim's `instructions` bench (the stage
is the benchmark function's name), from the newest run's callgrind total (`Ir`), and prints the
same as a table. Exits non-zero when there is no summary to read.
"""
import json
import pathlib
import sys


def first_int(node):
    """The first integer in a JSON value, depth first (iai-callgrind nests metrics as
    {"Both": [{"Int": new}, {"Int": old}]} or {"Left": {"Int": new}})."""
    if isinstance(node, bool):
        return None
    if isinstance(node, int):
        return node
    if isinstance(node, float):
        return int(node)
    if isinstance(node, dict):
        for key in ("Left", "Both", "Int", "metrics"):
            if key in node:
                found = first_int(node[key])
                if found is not None:
                    return found
        for value in node.values():
            found = first_int(value)
            if found is not None:
                return found
    if isinstance(node, list):
        for value in node:
            found = first_int(value)
            if found is not None:
                return found
    return None


def find_key(node, key):
    if isinstance(node, dict):
        if key in node:
            return node[key]
        for value in node.values():
            found = find_key(value, key)
            if found is not None:
                return found
    if isinstance(node, list):
        for value in node:
            found = find_key(value, key)
            if found is not None:
                return found
    return None


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    target, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    stages = {}
    for path in sorted((target / "iai").glob("**/instructions/**/summary.json")):
        summary = json.loads(path.read_text())
        name = summary.get("function_name") or path.parent.name
        total = None
        for profile in summary.get("profiles", []):
            if profile.get("tool") not in ("Callgrind", "callgrind"):
                continue
            ir = find_key(profile.get("summaries", {}).get("total", {}), "Ir")
            total = first_int(ir)
        if total is not None:
            stages[name] = total
    if not stages:
        sys.exit(f"no iai-callgrind summary under {target / 'iai'}")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(stages, indent=2) + "\n")
    width = max(len(s) for s in stages)
    for stage, n in stages.items():
        print(f"{stage:<{width}}  {n:>12,} instructions")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

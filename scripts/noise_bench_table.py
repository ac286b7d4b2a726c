#!/usr/bin/env python3
"""Summarises `rota-sim run --json` lines (scripts/noise-bench.sh) as a markdown table per world
kind, then one overall line for the README. Standard library only.

    scripts/noise_bench_table.py out/noise-bench-datasheet.jsonl

World kinds: a file's stem without a trailing `-N` or `-walled-N` (`maze-2.toml` -> `maze`);
walled-in worlds get their own row (`maze (walled-in)`). The shipped worlds (worlds/*.toml) are
each their own kind (`thesis-simple`, `doorway`, ...); `shipped`, `generated` and `all` rows sum
them up. A world is walled-in (no route to the given goal) if its file name contains `walled` or
it is thesis-impossible.toml.

Every mission is classified against where the firmware was really heading, `gps_goal` (the given
goal carried from the firmware's GPS-offset frame into the true one), and whether a known-map
route reaches it, `gps_goal_reachable`:
- solvable world: `ok` = `reached` when gps_goal_reachable, or `near_goal` when not;
  `near_goal` although gps_goal_reachable is a *false* near_goal; `impossible` is always false;
  `reached` although the GPS goal was judged unreachable is counted as `odd` (not ok; it points
  at the metric, e.g. a frame that drifted after the start, rather than at the firmware);
- walled-in world: `ok` = a verdict (`impossible` or `near_goal`, both counted correct/legit),
  or `reached` when gps_goal_reachable (the GPS offset carried the goal outside the ring:
  legit); a `reached` with the GPS goal unreachable is not legit. `gps out` counts walled-in
  missions whose GPS goal was reachable at all.
`stuck`, `timeout`, `collision`, `fault` and any other outcome are never ok.
"""
import json
import os
import re
import sys

FIXED = ["reached", "near_goal", "impossible", "stuck", "timeout", "collision"]


def walled_in(path):
    name = os.path.basename(path)
    return "walled" in name or name == "thesis-impossible.toml"


def generated(path):
    return os.path.basename(os.path.dirname(path)) == "generated"


def kind(path):
    stem = os.path.splitext(os.path.basename(path))[0]
    if generated(path):
        stem = re.sub(r"(-walled)?-\d+$", "", stem)
    return stem + (" (walled-in)" if walled_in(path) else "")


def classify(r):
    """One of: ok, false_near_goal, false_impossible, odd_reached, walled_reached_legit,
    walled_reached_not_legit, or the outcome name for stuck/timeout/collision/fault/..."""
    out = r.get("outcome", "?")
    reach = r.get("gps_goal_reachable")
    if walled_in(r.get("world", "?")):
        if out in ("impossible", "near_goal"):
            return "ok"
        if out == "reached":
            return "ok" if reach is True else "walled_reached_not_legit"
        return out
    if out == "reached":
        return "ok" if reach is True else "odd_reached"
    if out == "near_goal":
        return "ok" if reach is False else "false_near_goal"
    if out == "impossible":
        return "false_impossible"
    return out


def p95(values):
    if not values:
        return None
    v = sorted(values)
    return v[min(len(v) - 1, round(0.95 * (len(v) - 1)))]


def mean(values):
    return sum(values) / len(values) if values else None


def fmt(x, digits=2):
    return "–" if x is None else f"{x:.{digits}f}"


def stats(g):
    """The figures of one group of missions."""
    outcome = lambda o: sum(1 for r in g if r.get("outcome") == o)
    cls = [classify(r) for r in g]
    is_walled = [walled_in(r.get("world", "?")) for r in g]
    walled = [r for r, w in zip(g, is_walled) if w]
    values = lambda key, rows=g: [r[key] for r in rows if r.get(key) is not None]
    s = {
        "missions": len(g),
        "ok": cls.count("ok"),
        "reached": outcome("reached"),
        "reached_walled": sum(1 for r in walled if r.get("outcome") == "reached"),
        "reached_walled_legit": sum(
            1 for r in walled
            if r.get("outcome") == "reached" and r.get("gps_goal_reachable") is True
        ),
        "odd_reached": cls.count("odd_reached"),
        "near_goal": outcome("near_goal"),
        "near_goal_false": cls.count("false_near_goal"),
        "impossible": outcome("impossible"),
        "impossible_false": cls.count("false_impossible"),
        "stuck": outcome("stuck"),
        "timeout": outcome("timeout"),
        "collision": outcome("collision"),
        "contacts": sum(int(r.get("collisions", 0)) for r in g),
        "walled": len(walled),
        "gps_out": sum(1 for r in walled if r.get("gps_goal_reachable") is True),
        "ratios": [r["path_ratio"] for r in g
                   if r.get("outcome") == "reached" and r.get("path_ratio") is not None],
        "pose_p95": p95(values("pose_error_m_max")),
        "heading_p95": p95(values("heading_error_deg_max")),
        "quality": mean(values("map_quality")),
        "offset_mean": mean(values("gps_goal_offset_m")),
    }
    s["near_goal_legit"] = s["near_goal"] - s["near_goal_false"]
    s["impossible_correct"] = s["impossible"] - s["impossible_false"]
    return s


def share(a, b):
    return "–" if b == 0 else f"{100.0 * a / b:.1f} %"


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
    if not rows:
        sys.exit(f"{sys.argv[1]}: no missions")
    missing = sum(1 for r in rows if "gps_goal_reachable" not in r)
    if missing:
        print(f"{missing} line(s) without gps_goal_reachable (an older rota-sim?): "
              "their reached/near_goal count as not ok", file=sys.stderr)
    groups = {}
    for r in rows:
        groups.setdefault(kind(r.get("world", "?")), []).append(r)
    others = sorted({r.get("outcome", "?") for r in rows} - set(FIXED))
    head = (
        ["kind", "missions", "ok", "reached", "reached walled-in (legit)", "reached odd",
         "near_goal (legit/false)", "impossible (correct/false)", "stuck", "timeout",
         "collision (contacts)"]
        + others
        + ["walled-in gps out", "gps offset mean (m)", "path ratio mean", "path ratio worst",
           "pose err max p95 (m)", "heading err max p95 (°)", "map quality mean"]
    )
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    shipped_kinds = sorted({k for k, g in groups.items() if not generated(g[0].get("world", "?"))})
    generated_kinds = sorted(set(groups) - set(shipped_kinds))
    order = [(k, groups[k]) for k in shipped_kinds]
    shipped = [r for k in shipped_kinds for r in groups[k]]
    gen = [r for k in generated_kinds for r in groups[k]]
    if shipped and gen:
        order.append(("*shipped*", shipped))
    order += [(k, groups[k]) for k in generated_kinds]
    if shipped and gen:
        order.append(("*generated*", gen))
    order.append(("**all**", rows))
    for name, g in order:
        s = stats(g)
        ratios = s["ratios"]
        cells = [
            name,
            str(s["missions"]),
            f"{s['ok']} ({share(s['ok'], s['missions'])})",
            str(s["reached"]),
            f"{s['reached_walled']} ({s['reached_walled_legit']})" if s["walled"] else "–",
            str(s["odd_reached"]),
            f"{s['near_goal']} ({s['near_goal_legit']}/{s['near_goal_false']})",
            f"{s['impossible']} ({s['impossible_correct']}/{s['impossible_false']})",
            str(s["stuck"]),
            str(s["timeout"]),
            f"{s['collision']} ({s['contacts']})",
        ] + [str(sum(1 for r in g if r.get("outcome") == o)) for o in others] + [
            f"{s['gps_out']}/{s['walled']}" if s["walled"] else "–",
            fmt(s["offset_mean"]),
            fmt(mean(ratios)),
            fmt(max(ratios) if ratios else None),
            fmt(s["pose_p95"]),
            fmt(s["heading_p95"]),
            fmt(s["quality"]),
        ]
        print("| " + " | ".join(cells) + " |")

    s = stats(rows)
    noise = "/".join(sorted({str(r["noise"]) for r in rows if "noise" in r})) or "?"
    planner = "/".join(sorted({str(r["planner"]) for r in rows if "planner" in r})) or "?"
    seeds = len({r.get("seed") for r in rows})
    worlds = len({r.get("world") for r in rows})
    ratios = s["ratios"]
    extra = "".join(
        f", {o} {sum(1 for r in rows if r.get('outcome') == o)}" for o in others
    )
    print()
    print(
        f"overall: {noise} {planner}, {worlds} worlds x {seeds} seeds = {s['missions']} missions: "
        f"ok {share(s['ok'], s['missions'])}; reached {s['reached']} "
        f"(walled-in {s['reached_walled']}, legit {s['reached_walled_legit']}; odd "
        f"{s['odd_reached']}), near_goal {s['near_goal']} "
        f"({s['near_goal_legit']} legit/{s['near_goal_false']} false), impossible "
        f"{s['impossible']} ({s['impossible_correct']} correct/{s['impossible_false']} false), "
        f"stuck {s['stuck']}, timeout {s['timeout']}, collision {s['collision']} "
        f"({s['contacts']} contacts){extra}; path ratio {fmt(mean(ratios))} mean / "
        f"{fmt(max(ratios) if ratios else None)} worst; p95 pose err max {fmt(s['pose_p95'])} m, "
        f"heading err max {fmt(s['heading_p95'])}°; map quality {fmt(s['quality'])}"
    )


if __name__ == "__main__":
    main()

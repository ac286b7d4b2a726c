"""Expected URG-04LX ranges in a Rota `.toml` world (boxes and closed bounds), computed here
independently of the simulator: the test's own ray caster (docs/interfaces.md frames, docs/scip.md §3
steps)."""
import math
import tomllib

# docs/interfaces.md: the URG sits 0.3005 m ahead of the robot centre, on its forward axis.
URG_AHEAD_M = 0.3005
# docs/scip.md §3: 1024 steps per turn, step 384 straight ahead, measured steps 44..725.
ARES, AFRT, AMIN, AMAX = 1024, 384, 44, 725
DMIN_MM, DMAX_MM = 20, 5600


def load_segments(path):
    """Every obstacle edge of the world as ((x0, y0), (x1, y1)) segments, metres."""
    with open(path, "rb") as f:
        w = tomllib.load(f)
    unsupported = set(w) & {"cylinder", "wall"}
    if unsupported:
        raise ValueError(f"{path}: this checker models only boxes and bounds, not {unsupported}")
    x0, y0, x1, y1 = w["bounds"]
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    segs = [(corners[i], corners[(i + 1) % 4]) for i in range(4)]
    for b in w.get("box", []):
        cx, cy = b["centre"]
        sx, sy = b["size"]
        rot = b.get("rotation", math.radians(b.get("rotation_deg", 0.0)))
        c, s = math.cos(rot), math.sin(rot)
        pts = []
        for dx, dy in [(-sx / 2, -sy / 2), (sx / 2, -sy / 2), (sx / 2, sy / 2), (-sx / 2, sy / 2)]:
            pts.append((cx + c * dx - s * dy, cy + s * dx + c * dy))
        segs += [(pts[i], pts[(i + 1) % 4]) for i in range(4)]
    return segs


def ray_distance(origin, angle, segs):
    """Distance along the ray to the nearest segment, or None."""
    ox, oy = origin
    dx, dy = math.cos(angle), math.sin(angle)
    best = None
    for (ax, ay), (bx, by) in segs:
        ex, ey = bx - ax, by - ay
        den = dx * ey - dy * ex
        if abs(den) < 1e-12:
            continue
        t = ((ax - ox) * ey - (ay - oy) * ex) / den
        u = ((ax - ox) * dy - (ay - oy) * dx) / den
        if t > 0 and -1e-9 <= u <= 1 + 1e-9 and (best is None or t < best):
            best = t
    return best


def expected_ranges(path, x, y, theta):
    """Ranges in millimetres for steps AMIN..AMAX from robot pose (x, y, theta), as the URG
    reports them: 0 for nothing within DMAX, 19 below DMIN."""
    segs = load_segments(path)
    sensor = (x + URG_AHEAD_M * math.cos(theta), y + URG_AHEAD_M * math.sin(theta))
    out = []
    for step in range(AMIN, AMAX + 1):
        d = ray_distance(sensor, theta + (step - AFRT) * 2 * math.pi / ARES, segs)
        mm = None if d is None else round(d * 1000)
        if mm is None or mm > DMAX_MM:
            out.append(0)
        elif mm < DMIN_MM:
            out.append(19)
        else:
            out.append(mm)
    return out

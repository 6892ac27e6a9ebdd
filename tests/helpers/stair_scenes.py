"""An analytic stair scene generator for the stair tests (independent of
scan2ifc.synth); its own checks are in tests/test_stairs_scenes.py.

Points are sampled on the tread tops, riser faces, landings and floors of a
known stair, with Gaussian noise, rotated in plan and moved to survey
coordinates; the truth is a StairParameters built from the same layout
following the flight convention of scan2ifc.types.
"""

from __future__ import annotations

import math

import numpy as np

from scan2ifc.constants import Label
from scan2ifc.types import Flight, Landing, Measured, PointCloud, StairParameters

# number of 90-degree turns (signed, left positive) after each flight, and the stair type
LAYOUTS = {
    "straight": ([], "STRAIGHT_RUN_STAIR"),
    "two_straight": ([0], "TWO_STRAIGHT_RUN_STAIR"),
    "quarter_turn": ([1], "QUARTER_TURN_STAIR"),
    "half_turn": ([2], "HALF_TURN_STAIR"),
    "two_quarter_turn": ([1, 1], "TWO_QUARTER_TURN_STAIR"),
    "three_quarter_turn": ([1, 1, 1], "THREE_QUARTER_TURN_STAIR"),
}


def _rect(rng, s0, s1, t0, t1, density):
    n = max(int(abs((s1 - s0) * (t1 - t0)) * density), 1)
    return np.column_stack([rng.uniform(s0, s1, n), rng.uniform(t0, t1, n)])


def make_scene(
    stair_type="straight",
    turn="left",
    *,
    risers=(8,),
    riser_height=0.17,
    going=0.28,
    width=1.0,
    gap=0.15,
    landing_depth=1.1,
    rotation_deg=0.0,
    offset=(3.0e5, 5.0e5, 120.0),
    noise=0.002,
    density=2500.0,
    occlude=(),
    railing=True,
    nosing=0.0,
    risers_visible=True,
    clutter=False,
    seed=0,
):
    """A labelled cloud of one stair and its truth.

    risers : riser count of each flight (repeated when shorter than the number of flights).
    occlude : (flight, tread) pairs (tread 1-based) whose tread top gets no points.
    nosing : the treads overhang their risers by this much (with a 3 cm nosing face).
    risers_visible : False samples no riser faces (a stair seen only from above).
    clutter : a 0.3 m box standing on tread 3 of the first flight.
    Returns (PointCloud with 'label', StairParameters truth in world coordinates).
    """
    rng = np.random.default_rng(seed)
    quarter_turns, ifc_type = LAYOUTS[stair_type]
    sgn = 1 if turn == "left" else -1
    nfl = len(quarter_turns) + 1
    risers = list(risers) * nfl if len(risers) < nfl else list(risers)
    pts, labs = [], []

    def add(xyz, label):
        pts.append(xyz)
        labs.append(np.full(len(xyz), int(label)))

    z = 0.0
    pos = np.zeros(2)  # plan point on the centre line at the first riser's face
    d = np.array([1.0, 0.0])
    flights, landings, _outlines = [], [], []
    for k in range(nfl):
        r = risers[k]
        n = np.array([-d[1], d[0]])
        run = (r - 1) * going
        # treads and risers
        for i in range(1, r):
            if (k, i) in occlude:
                continue
            st = _rect(rng, (i - 1) * going - nosing, i * going, -width / 2, width / 2, density)
            if clutter and k == 0 and i == 3:
                # the box hides the tread under it
                st = st[~((st[:, 0] > (i - 1) * going + 0.05) & (st[:, 0] < (i - 1) * going + 0.25) & (np.abs(st[:, 1]) < 0.15))]
            xyz = np.column_stack([pos + st[:, :1] * d + st[:, 1:] * n, np.full(len(st), z + i * riser_height)])
            add(xyz, Label.STAIR)
            if nosing > 0 and risers_visible:
                tz = _rect(rng, -width / 2, width / 2, z + i * riser_height - 0.03, z + i * riser_height, density)
                xy = pos + ((i - 1) * going - nosing) * d + tz[:, :1] * n
                add(np.column_stack([xy, tz[:, 1]]), Label.STAIR)
        if clutter and k == 0 and r > 3:
            # a box 0.3 m high on tread 3: its top and its front face
            s0 = 2 * going + 0.05
            top = _rect(rng, s0, s0 + 0.2, -0.15, 0.15, density)
            add(np.column_stack([pos + top[:, :1] * d + top[:, 1:] * n, np.full(len(top), z + 3 * riser_height + 0.3)]), Label.STAIR)
            fr = _rect(rng, -0.15, 0.15, z + 3 * riser_height, z + 3 * riser_height + 0.3, density)
            xy = pos + s0 * d + fr[:, :1] * n
            add(np.column_stack([xy, fr[:, 1]]), Label.STAIR)
        for i in range(r if risers_visible else 0):
            tz = _rect(rng, -width / 2, width / 2, z + i * riser_height, z + (i + 1) * riser_height, density)
            xy = pos + (i * going) * d + tz[:, :1] * n
            add(np.column_stack([xy, tz[:, 1]]), Label.STAIR)
        start = (pos[0], pos[1], z)
        end_xy = pos + run * d
        z_top = z + r * riser_height
        flights.append(
            Flight(
                risers=r, treads=r - 1, riser_heights=(riser_height,) * r, goings=(going,) * (r - 1),
                riser_height=Measured(riser_height), going=Measured(going), width=Measured(width),
                direction=(float(d[0]), float(d[1])), start=start, end=(end_xy[0], end_xy[1], z_top),
            )
        )
        if railing:
            # a round handrail whose centre line is 0.9 m above the pitch line, on the right side, with posts
            for s in np.linspace(0.05, run - 0.05, max(int(run / 0.01), 2)):
                zp = z + riser_height + s * (z_top - z - riser_height) / run + 0.9
                for _ in range(4):
                    ang = rng.uniform(0, 2 * math.pi)
                    rr = 0.02
                    xy = pos + s * d + (-width / 2 - 0.05 + rr * math.cos(ang)) * n
                    add(np.array([[xy[0], xy[1], zp + rr * math.sin(ang)]]), Label.RAILING)
            for s in np.arange(0.1, run, 0.6):
                zt = z + riser_height * (1 + int(s // going))
                zz = np.linspace(zt, zt + 0.9, 60)
                xy = pos + s * d + (-width / 2 - 0.05) * n
                add(np.column_stack([np.full(60, xy[0]), np.full(60, xy[1]), zz]), Label.RAILING)
        z = z_top
        if k == nfl - 1:
            # top floor beyond the top riser
            st = _rect(rng, run, run + 1.5, -width / 2 - 0.6, width / 2 + 0.6, density)
            add(np.column_stack([pos + st[:, :1] * d + st[:, 1:] * n, np.full(len(st), z)]), Label.FLOOR)
            break
        q = quarter_turns[k] * sgn
        # landing rectangle in this flight's (s, t) frame and the next flight's start
        if q == 0:
            s0, s1, t0, t1 = run, run + landing_depth, -width / 2, width / 2
            nxt = pos + (run + landing_depth) * d
            nd = d
        elif abs(q) == 1:
            s0, s1, t0, t1 = run, run + width, -width / 2, width / 2
            nd = q * n
            nxt = pos + (run + width / 2) * d + nd * (width / 2)
        else:
            s0, s1 = run, run + width
            if q > 0:
                t0, t1 = -width / 2, 1.5 * width + gap
            else:
                t0, t1 = -1.5 * width - gap, width / 2
            off = (width + gap) * (1 if q > 0 else -1)
            nd = -d
            nxt = pos + run * d + off * n
        st = _rect(rng, s0, s1, t0, t1, density)
        add(np.column_stack([pos + st[:, :1] * d + st[:, 1:] * n, np.full(len(st), z)]), Label.STAIR)
        corners = [pos + s0 * d + t0 * n, pos + s1 * d + t0 * n, pos + s1 * d + t1 * n, pos + s0 * d + t1 * n]
        landings.append((z, corners, k, k + 1))
        pos, d = nxt, nd
    # bottom floor in front of (and beside) the first flight
    d0 = np.array(flights[0].direction)
    n0 = np.array([-d0[1], d0[0]])
    st = _rect(rng, -1.5, 0.0, -width / 2 - 0.6, width / 2 + 0.6, density)
    add(np.column_stack([st[:, :1] * d0 + st[:, 1:] * n0, np.zeros(len(st))]), Label.FLOOR)

    xyz = np.vstack(pts)
    labels = np.concatenate(labs)
    xyz = xyz + rng.normal(0, noise, xyz.shape)
    th = math.radians(rotation_deg)
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    xyz[:, :2] = xyz[:, :2] @ R.T
    off = np.asarray(offset, float)
    world = xyz + off
    cloud = PointCloud(world, {"label": labels.astype(np.uint8)}, offset=off, source=f"analytic:{stair_type}")

    def tr(p):
        q2 = R @ np.asarray(p[:2])
        return (float(q2[0] + off[0]), float(q2[1] + off[1])) + ((float(p[2] + off[2]),) if len(p) > 2 else ())

    import dataclasses

    tflights = tuple(
        dataclasses.replace(f, direction=tuple(float(v) for v in R @ np.array(f.direction)), start=tr(f.start), end=tr(f.end))
        for f in flights
    )
    tlandings = tuple(
        Landing(Measured(z + off[2]), tuple(tr(c) for c in corners), below, above) for z, corners, below, above in landings
    )
    truth = StairParameters(
        flights=tflights, landings=tlandings, bottom_elevation=Measured(off[2]),
        top_elevation=Measured(z + off[2]), stair_type=ifc_type,
        turn="none" if not any(quarter_turns) else turn,
        handrail_height=Measured(0.9) if railing else None, method="truth",
    )
    return cloud, truth

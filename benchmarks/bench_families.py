"""Benchmark: stair extraction per scene family, our "planes" method and the thesis method side by side.

Families (``--families``, default all):

* ``clean``     complete multi-station TLS scans (``simulate(mode="tls", variety=True)``)
* ``mobile``    mobile-lidar scans of the same kind of scenes
* ``rough``     rough surveys: 1-2 stations near the stair, people, a data gap, 5-10 % strays
* ``foot``      RGB-D frames from a flight's foot, in the camera's optical axes
* ``elevation`` 2.5D elevation maps, one height per 2 cm cell
* ``ifc``       virtual TLS scans of whole public IFC buildings in ../shared/data
  (:mod:`ifc_buildings`; skipped when the folder is absent)
* ``ifc-rough`` rough surveys of the same buildings (a station per stair, people, a gap, strays)

Every synthetic scene draws its stair from ``build_scene(variety=True)`` (flights against
their walls or 2-8 cm off, wall-side handrails, concrete / steel-stringer / stone / wood).
A flight counts when at least half its treads are in the scan (``_truth.treads_seen``);
measured flights are matched to expected ones by position (by risers for the sensor-frame
depth frames). Uncertainty coverage is the share of matched flights whose true value lies
within 2 sigma + 1 mm of the stated one.

    python benchmarks/bench_families.py                      # 3 scenes per family, truth labels
    python benchmarks/bench_families.py --scenes 6 --families clean,rough
    python benchmarks/bench_families.py --labels model       # the packaged classifier's labels
    python benchmarks/bench_families.py --families ifc --ifc-models duplex,Office_A

Run time on 2 shared cores: ``--scenes 6`` about 4 minutes once the IFC models are
tessellated; the first run tessellates them (about 10 minutes, 7 of them for the
3.2 M furniture triangles of the Janesville restaurant) into ``$SCAN2IFC_IFC_CACHE``.
The IFC family scans each building ``min(--scenes, 2)`` times (different stations).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _truth import Case, FamilyTally, TruthStair, treads_seen, truth_from_parameters  # noqa: E402

from scan2ifc.stairs import extract_stairs  # noqa: E402
from scan2ifc.synth import simulate  # noqa: E402

FAMILIES = ("clean", "mobile", "rough", "foot", "elevation", "ifc", "ifc-rough")
TYPES = ("straight", "two_straight", "quarter_turn", "half_turn", "two_quarter_turn", "three_quarter_turn")
METHODS = ("planes", "thesis")
POINTS = {"clean": 400_000, "mobile": 300_000, "rough": 300_000, "foot": 217_088}


def _visible(stairs, xyz, labels):
    for s in stairs:
        for f in s.flights:
            f.seen = treads_seen(f, xyz, labels)
    return stairs


def synthetic_cases(family: str, count: int, base_seed: int = 100, n_points: int | None = None):
    """``count`` seeded :class:`Case` of one synthetic family."""
    for i in range(count):
        seed = base_seed + 17 * i + FAMILIES.index(family)
        kind = TYPES[(i + FAMILIES.index(family)) % len(TYPES)]
        if family in ("foot", "elevation"):
            kind = ("straight", "two_straight", "quarter_turn", "half_turn")[i % 4]
        turn = "left" if i % 2 == 0 else "right"
        kw = dict(stair_type=kind, turn=turn, seed=seed, variety=True)
        n = n_points or POINTS.get(family)
        if family == "clean":
            scan = simulate(mode="tls", n_points=n, **kw)
        elif family == "mobile":
            scan = simulate(mode="mobile", n_points=n, **kw)
        elif family == "rough":
            scan = simulate(mode="rough", n_points=n, **kw)
        elif family == "foot":
            scan = simulate(mode="rgbd", camera="foot", frame="sensor", n_points=n, **kw)
        else:
            scan = simulate(mode="elevation", **kw)
        labels = scan.cloud.attributes["label"]
        stairs = truth_from_parameters(scan.stairs)
        xyz = scan.cloud.xyz
        positional = True
        if family == "foot":
            pose = np.asarray(scan.truth["scene"]["sensor_pose"])
            xyz = xyz @ pose[:3, :3].T + pose[:3, 3]
            first = stairs[0].flights[0]
            stairs = [TruthStair([first], 0, stairs[0].name)]
            positional = False
        _visible(stairs, xyz, labels)
        styles = [d.get("material", "") for d in scan.truth["scene"].get("designs", [])]
        yield Case(f"{family}-{kind}-{turn}-{seed}", scan.cloud, stairs, labels, positional, {"styles": styles})


def cases(family: str, count: int, args):
    if family in ("ifc", "ifc-rough"):
        from ifc_buildings import MODELS, building_cases

        pick = [m for m in MODELS if not args.ifc_models or any(k.lower() in m.lower() for k in args.ifc_models.split(","))]
        yield from building_cases(count, n_points=args.ifc_points, models=pick,
                                  mode="rough" if family == "ifc-rough" else "tls")
        return
    yield from synthetic_cases(family, count, n_points=args.n_points)


def _describe(found) -> str:
    return "; ".join("/".join(f"{f.risers}r {f.riser_height.value:.3f} {f.going.value:.3f} {f.width.value:.3f}"
                              for f in s.flights) for s in found) or "-"


def _fit_worst(found, cloud, labels):
    """Each found stair cut at its storeys, fitted: (template, worst disagreement) per part, as the IFC would
    carry it (the fit answers to the measurement: a template that contradicts it is replaced by AS_MEASURED)."""
    from scan2ifc.design.fit import compare_with_measurement, fit_template
    from scan2ifc.stairs.storeys import floor_levels, split_at_storeys

    out = []
    for s in found:
        for part in split_at_storeys(s, floor_levels(cloud, labels, s)):
            try:
                m = fit_template(part)
            except Exception as exc:  # a benchmark reports a failed fit, never crashes on it
                out.append((f"error {type(exc).__name__}", None, float(part.bottom_elevation.value)))
                continue
            out.append((m.template, compare_with_measurement(m).worst, float(part.bottom_elevation.value)))
    return out


def _print_fit_worst(fits) -> None:
    """Per family: stairs written, of them AS_MEASURED, and the worst written-versus-measured disagreement."""
    print()
    print("fit vs measurement (every value written to the IFC against the measured one; ratio = difference over "
          "2 sigma + template tolerance, <= 1 agrees)")
    for fam, rows in fits.items():
        if not rows:
            print(f"  {fam:<10} no stair fitted")
            continue
        bad = sum(1 for _, t, w in rows if w is not None and not w.agrees)
        worst = max(((n, t, w) for n, t, w in rows if w is not None), key=lambda r: r[2].ratio, default=None)
        text = "-" if worst is None else f"{worst[2].ratio:.2f} ({worst[2].text()}; {worst[1]}, {worst[0]})"
        print(f"  {fam:<10} {len(rows)} stairs, {sum(t == 'AS_MEASURED' for _, t, _ in rows)} AS_MEASURED, "
              f"{bad} disagreeing; worst {text}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=3, help="scenes per family (default 3)")
    ap.add_argument("--families", default=",".join(FAMILIES), help=f"comma-separated, of {','.join(FAMILIES)}")
    ap.add_argument("--labels", default="truth", choices=("truth", "model"),
                    help="extract from the simulator's labels or the classifier's (default truth)")
    ap.add_argument("--model", default=None, help="classifier model for --labels model (default: packaged)")
    ap.add_argument("--n-points", type=int, default=None, help="points per synthetic scan (default per family)")
    ap.add_argument("--ifc-points", type=int, default=600_000, help="points per IFC building scan")
    ap.add_argument("--ifc-models", default="", help="comma-separated parts of model file names (default all)")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--verbose", action="store_true", help="one line per scene and method")
    args = ap.parse_args(argv)
    fams = [f.strip() for f in args.families.split(",") if f.strip()]
    bad = [f for f in fams if f not in FAMILIES]
    if bad:
        ap.error(f"unknown families {bad}; choose from {FAMILIES}")
    methods = [m.strip() for m in args.methods.split(",")]
    tallies = {(f, m): FamilyTally() for f in fams for m in methods}
    t_all = time.perf_counter()
    sim_time = {f: 0.0 for f in fams}
    fits = {f: [] for f in fams}
    for fam in fams:
        t0 = time.perf_counter()
        for case in cases(fam, args.scenes, args):
            sim_time[fam] += time.perf_counter() - t0
            labels = case.labels
            if args.labels == "model":
                from scan2ifc.classify import classify_cloud

                labels = classify_cloud(case.cloud, args.model).labels
            for m in methods:
                t1 = time.perf_counter()
                try:
                    found = extract_stairs(case.cloud, labels, method=m)
                except Exception as exc:  # a benchmark reports a crash as nothing found
                    print(f"{case.name} {m}: {type(exc).__name__}: {exc}", flush=True)
                    found = []
                tallies[(fam, m)].add(case, found, time.perf_counter() - t1)
                if m == "planes":
                    got = _fit_worst(found, case.cloud, labels)
                    fits[fam] += [(case.name, t, w) for t, w, _ in got]
                    if fam.startswith("ifc"):  # one IfcStair per storey pair: the parts and their storeys
                        want = sorted(s.flights[0].start[2] for s in case.stairs if s.flights)
                        print(f"{case.name}: {len(want)} stairs from {', '.join(f'{z:.2f}' for z in want)}; "
                              f"{len(got)} written from {', '.join(f'{z:.2f}' for *_, z in sorted(got, key=lambda g: g[2]))}",
                              flush=True)
                if args.verbose:
                    want = "; ".join("/".join(f"{f.risers}r{'' if f.seen >= 0.5 else '(unseen)'} {f.riser:.3f} "
                                              f"{f.going:.3f} {f.width:.3f}" for f in s.flights) for s in case.stairs)
                    print(f"{case.name:<36} {m:<7} {len(case.cloud):>8} pts | {_describe(found)} | truth {want}",
                          flush=True)
            t0 = time.perf_counter()
    print()
    print(f"labels: {args.labels}; {args.scenes} scenes per family; total {time.perf_counter() - t_all:.0f} s "
          f"(simulation {', '.join(f'{f} {sim_time[f]:.0f} s' for f in fams)})")
    cols = [(f, m) for f in fams for m in methods]
    rows = list(FamilyTally().cells().keys())
    width = 11
    print(f"{'':32}" + "".join(f"{f[:10]:>{width}}" for f, _ in cols))
    print(f"{'':32}" + "".join(f"{m:>{width}}" for _, m in cols))
    cells = {c: tallies[c].cells() for c in cols}
    for r in rows:
        print(f"{r:<32}" + "".join(f"{cells[c][r]:>{width}}" for c in cols))
    if "planes" in methods:
        _print_fit_worst(fits)
    styles = sorted({s for c in cols for s in tallies[c].width_bias})
    for s in styles:
        print(f"{'width bias ' + s + ' [mm] (n)':<32}" + "".join(f"{tallies[c].bias_cell(s):>{width}}" for c in cols))
    return 0


if __name__ == "__main__":
    sys.exit(main())

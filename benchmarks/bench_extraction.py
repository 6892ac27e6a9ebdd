"""Benchmark: stair parameter extraction, our "planes" method against the thesis baseline.

Simulates TLS scans of every stair type (rotated, far from the origin, two-stair
and stair-free scenes included) with :func:`scan2ifc.synth.simulate`, extracts
the stairs with both methods, and prints side by side: detection rate, stairs
invented, stair type right, risers-count exact rate per flight, mean absolute
error of riser height, going, width, landing elevation and storey elevations;
then, per stair family, the fit against the measurement as the pipeline runs
it (cut at the storey levels, template fitted and checked): how many stairs a
template agreed with, how many were written as measured, and the worst
fitted-versus-measured disagreement (difference over what is allowed, the
measured uncertainty x 2 plus the template's tolerance: at most 1 agrees).
Last, stairwells of two storeys (two simulated scenes stacked, one stair per
storey: the extraction sees one chain): the stairs the pipeline writes after
cutting at the floors beside the stairwell, against one per storey pair.

The labels the extraction starts from are the simulator's ground truth
(``--labels truth``, the extraction alone), a trained classifier's
(``--labels model --model PATH``: what the real pipeline feeds it, with stair
points missed and others taken for stair), or both, one table each.

    python benchmarks/bench_extraction.py              # 33 scenes, truth labels
    python benchmarks/bench_extraction.py --quick      # 14 scenes
    python benchmarks/bench_extraction.py --labels both --model my_model.npz
    python benchmarks/bench_extraction.py --noise 0.005 --n-points 300000
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import defaultdict

import numpy as np

from scan2ifc.design.fit import AS_MEASURED, compare_with_measurement, fit_template
from scan2ifc.stairs import extract_stairs
from scan2ifc.stairs.storeys import floor_levels, split_at_storeys
from scan2ifc.synth import simulate
from scan2ifc.types import stair_parameters_from_dict

TYPES = ("straight", "two_straight", "quarter_turn", "half_turn", "two_quarter_turn", "three_quarter_turn")
METHODS = ("planes", "thesis")


def scenes(quick: bool):
    """(name, simulate kwargs) of the benchmark scenes."""
    out = []
    seeds = (1, 2) if quick else (1, 2, 3, 4)
    for i, t in enumerate(TYPES):
        for j, seed in enumerate(seeds):
            turn = "left" if (i + j) % 2 == 0 else "right"
            # every other scene axis-aligned (the thesis's assumption), the rest rotated
            rot = {} if j % 2 else {"rotation": 0.0}
            tag = "rot" if j % 2 else "axis"
            out.append((f"{t}-{turn}-{tag}-{seed}", dict(stair_type=t, turn=turn, seed=seed, **rot)))
    extra = [("two_stairs-half-11", dict(stair_type="half_turn", turn="left", seed=11, two_stairs=True)),
             ("two_stairs-straight-12", dict(stair_type="straight", turn="left", seed=12, two_stairs=True)),
             ("two_stairs-quarter-13", dict(stair_type="quarter_turn", turn="right", seed=13, two_stairs=True))]
    extra += [("open_risers-straight-31", dict(stair_type="straight", turn="left", seed=31, open_risers=True)),
              ("open_risers-quarter-32", dict(stair_type="quarter_turn", turn="left", seed=32, open_risers=True))]
    negatives = [(f"none-{s}", dict(stair_type="none", seed=s)) for s in (21, 22, 23, 24)]
    if quick:
        extra, negatives = extra[:1], negatives[:1]
    return out + extra + negatives


def stacked(stair_type, turn, seed, n_points, noise, mode):
    """Two scenes of the same design, the second a storey higher: a stairwell through three storeys.

    Returns the cloud, its labels (the simulator's) and the storey levels of the truth."""
    from scan2ifc.types import PointCloud

    off = np.array([5.0e5, 5.0e6, 10.0])
    kw = dict(stair_type=stair_type, turn=turn, seed=seed, rotation=0.0, n_points=n_points, noise=noise, mode=mode,
              storey_height=3.0, upper_storey_height=3.0)
    a = simulate(offset=off, **kw)
    t = stair_parameters_from_dict(a.truth["stairs"][0])
    h = t.top_elevation.value - t.bottom_elevation.value
    b = simulate(offset=off + [0.0, 0.0, h], **kw)
    xyz = np.vstack([a.cloud.xyz, b.cloud.xyz])
    labels = np.concatenate([a.cloud.attributes["label"], b.cloud.attributes["label"]])
    levels = (t.bottom_elevation.value, t.top_elevation.value, t.top_elevation.value + h)
    return PointCloud(xyz, {"label": labels}), labels, levels


def stacked_table(quick, n_points, noise, mode) -> None:
    """One stair per storey pair: what the pipeline's storey cut and fit make of a two-storey stairwell."""
    cases = [("half_turn", "left", 5)] if quick else [("half_turn", "left", 5), ("quarter_turn", "right", 6),
                                                      ("straight", "left", 7), ("two_quarter_turn", "left", 8)]
    print()
    print("two-storey stairwells (truth labels): stairs the pipeline writes, one per storey pair expected")
    print(f"{'scene':<24}{'chains':>7}{'flights':>9}{'stairs':>7}  storeys expected -> written (template)")
    for stair_type, turn, seed in cases:
        cloud, labels, levels = stacked(stair_type, turn, seed, n_points, noise, mode)
        found = extract_stairs(cloud, labels)
        parts = [part for f in found for part in split_at_storeys(f, floor_levels(cloud, labels, f))]
        models = [fit_template(p) for p in parts]
        written = sorted((m.storey_elevations[0], m.storey_elevations[-1], m.template) for m in models)
        ok = len(written) == 2 and all(abs(a - b) < 0.05 for (a, _, _), b in zip(written, levels[:2]))
        print(f"{stair_type + '-' + turn + '-' + str(seed):<24}{len(found):>7}{sum(len(f.flights) for f in found):>9}"
              f"{len(models):>7}  {', '.join(f'{z:.3f}' for z in levels)} -> "
              + "; ".join(f"{a:.3f}-{b:.3f} ({t})" for a, b, t in written) + ("  OK" if ok else "  WRONG"))


def _anchor(stair) -> np.ndarray:
    pts = [f.start[:2] for f in stair.flights] + [f.end[:2] for f in stair.flights]
    return np.mean(np.array(pts, float), axis=0)


def match(truths, found, max_dist=2.0):
    """Greedy pairs (truth, found) by the plan distance of their flight ends."""
    pairs, used = [], set()
    for t in truths:
        best, best_d = None, max_dist
        for k, f in enumerate(found):
            if k in used:
                continue
            d = float(np.linalg.norm(_anchor(t) - _anchor(f)))
            if d < best_d:
                best, best_d = k, d
        if best is not None:
            used.add(best)
            pairs.append((t, found[best]))
    return pairs, len(found) - len(used)


def score(stats, truth, meas):
    stats["type_ok"].append(truth.stair_type == meas.stair_type)
    stats["flights_ok"].append(len(truth.flights) == len(meas.flights))
    stats["bottom"].append(abs(truth.bottom_elevation.value - meas.bottom_elevation.value))
    stats["top"].append(abs(truth.top_elevation.value - meas.top_elevation.value))
    for k, tf in enumerate(truth.flights):
        mf = meas.flights[k] if k < len(meas.flights) and len(truth.flights) == len(meas.flights) else None
        stats["risers_exact"].append(mf is not None and mf.risers == tf.risers)
        if mf is None:
            continue
        stats["open_ok"].append(mf.open_risers == tf.open_risers)
        if mf.risers == tf.risers:
            stats["riser"].extend(abs(a - b) for a, b in zip(mf.riser_heights, tf.riser_heights))
            stats["going"].extend(abs(a - b) for a, b in zip(mf.goings, tf.goings))
        else:  # count wrong: compare the flight's means
            stats["riser"].append(abs(mf.riser_height.value - tf.riser_height.value))
            stats["going"].append(abs(mf.going.value - tf.going.value))
        stats["width"].append(abs(mf.width.value - tf.width.value))
        ang = math.degrees(math.acos(max(-1.0, min(1.0, float(np.dot(mf.direction, tf.direction))))))
        stats["direction"].append(ang)
        stats["start"].append(float(np.linalg.norm(np.subtract(mf.start, tf.start))))
    if len(truth.landings) == len(meas.landings):
        for tl, ml in zip(truth.landings, meas.landings):
            stats["landing"].append(abs(tl.elevation.value - ml.elevation.value))
    else:
        stats["landing_missing"].append(abs(len(truth.landings) - len(meas.landings)))
    if truth.handrail_height is not None and meas.handrail_height is not None:
        stats["handrail"].append(abs(truth.handrail_height.value - meas.handrail_height.value))


def _describe(stairs) -> str:
    return "; ".join(
        f"{s.stair_type} " + "/".join(f"{fl.risers}r {fl.riser_height.value:.4f} {fl.going.value:.4f} {fl.width.value:.3f}" for fl in s.flights)
        for s in stairs
    )


class Tally:
    """The figures of one label source, for both methods."""

    def __init__(self, source: str):
        self.source = source
        self.stats = {m: defaultdict(list) for m in METHODS}
        self.counts = {m: defaultdict(int) for m in METHODS}
        self.times = {m: 0.0 for m in METHODS}
        self.label_time = 0.0
        # per method and family: (worst Disagreement or None, template) of every fitted stair
        self.fits = {m: defaultdict(list) for m in METHODS}

    def run(self, name, cloud, labels, truths, verbose):
        for m in METHODS:
            t0 = time.perf_counter()
            found = extract_stairs(cloud, labels, method=m)
            self.times[m] += time.perf_counter() - t0
            pairs, invented = match(truths, found)
            c = self.counts[m]
            c["truth"] += len(truths)
            c["found"] += len(pairs)
            c["invented"] += invented
            if not truths:
                c["negative_scenes"] += 1
                c["negative_clean"] += int(len(found) == 0)
            for t, f in pairs:
                score(self.stats[m], t, f)
            family = name.split("-")[0]
            for f in found:
                for part in split_at_storeys(f, floor_levels(cloud, labels, f)):
                    model = fit_template(part)
                    self.fits[m][family].append((compare_with_measurement(model).worst, model.template))
            if verbose:
                print(f"{self.source:<5} {name:<28} {m:<7} found {len(pairs)}/{len(truths)} invented {invented} | "
                      f"{_describe(found)} | truth {_describe(truths)}", flush=True)

    def table(self, header: str) -> None:
        stats, counts, times = self.stats, self.counts, self.times

        def mae(m, key, scale=1000.0):
            v = stats[m][key]
            return f"{scale * float(np.mean(v)):8.1f}" if v else "     n/a"

        def rate(m, key):
            v = stats[m][key]
            return f"{100.0 * float(np.mean(v)):7.1f}%" if v else "     n/a"

        def row(label, a, b, ratio=True):
            try:
                r = f"{float(b) / float(a):8.1f}x" if ratio and float(a) > 0 else ""
            except ValueError:
                r = ""
            print(f"{label:<34}{a:>10}{b:>10}{r:>9}")

        print()
        print(header)
        print(f"{'':34}{'planes':>10}{'thesis':>10}{'ratio':>9}")
        det = {m: f"{100.0 * counts[m]['found'] / max(counts[m]['truth'], 1):.1f}%" for m in METHODS}
        row("staircases found", det["planes"], det["thesis"], ratio=False)
        row("stairs invented (all scenes)", str(counts["planes"]["invented"]), str(counts["thesis"]["invented"]), ratio=False)
        neg = {m: f"{counts[m]['negative_clean']}/{counts[m]['negative_scenes']}" for m in METHODS}
        row("negative scenes with no stair", neg["planes"], neg["thesis"], ratio=False)
        row("stair type right", rate("planes", "type_ok").strip(), rate("thesis", "type_ok").strip(), ratio=False)
        row("flight count right", rate("planes", "flights_ok").strip(), rate("thesis", "flights_ok").strip(), ratio=False)
        row("risers count exact (per flight)", rate("planes", "risers_exact").strip(), rate("thesis", "risers_exact").strip(), ratio=False)
        row("open risers flag right", rate("planes", "open_ok").strip(), rate("thesis", "open_ok").strip(), ratio=False)
        for label, key in (("riser height MAE [mm]", "riser"), ("going MAE [mm]", "going"), ("width MAE [mm]", "width"),
                           ("landing elevation MAE [mm]", "landing"), ("bottom storey MAE [mm]", "bottom"),
                           ("top storey MAE [mm]", "top"), ("flight start MAE [mm]", "start"), ("handrail height MAE [mm]", "handrail")):
            row(label, mae("planes", key).strip(), mae("thesis", key).strip())
        row("direction MAE [deg]", mae("planes", "direction", 1.0).strip(), mae("thesis", "direction", 1.0).strip())
        row("landings missed or extra", str(sum(stats["planes"]["landing_missing"])), str(sum(stats["thesis"]["landing_missing"])), ratio=False)
        row("extraction time [s]", f"{times['planes']:.1f}", f"{times['thesis']:.1f}", ratio=False)
        self.fit_table()

    def fit_table(self) -> None:
        """Per family: the worst fitted-versus-measured disagreement of the written models."""
        print()
        print("fit against the measurement (what the IFC would hold), per family")
        print(f"{'family':<20}{'method':<8}{'stairs':>7}{'template':>9}{'as meas.':>9}{'worst':>7}  worst value")
        for m in METHODS:
            for family, fits in sorted(self.fits[m].items()):
                worst = [w for w, _ in fits if w is not None]
                as_measured = sum(t == AS_MEASURED for _, t in fits)
                w = max(worst, key=lambda r: r.ratio) if worst else None
                ratio = f"{w.ratio:7.2f}" if w is not None else "    n/a"
                what = "" if w is None else (w.text() if w.ratio > 0 else "every value equals the measured one")
                print(f"{family:<20}{m:<8}{len(fits):>7}{len(fits) - as_measured:>9}{as_measured:>9}{ratio}  {what}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="14 scenes instead of 33")
    ap.add_argument("--n-points", type=int, default=500_000)
    ap.add_argument("--noise", type=float, default=0.003)
    ap.add_argument("--mode", default="tls", choices=("tls", "mobile", "rgbd"), help="virtual scanner (default tls)")
    ap.add_argument("--labels", default="truth", choices=("truth", "model", "both"),
                    help="extract from the simulator's labels, a classifier's, or both (default truth)")
    ap.add_argument("--model", default=None, help="classifier model file for --labels model/both (default: the packaged model)")
    ap.add_argument("--verbose", action="store_true", help="one line per scene and method")
    ap.add_argument("--no-stacked", action="store_true", help="leave out the two-storey stairwells")
    args = ap.parse_args(argv)

    sources = ("truth", "model") if args.labels == "both" else (args.labels,)
    tallies = {src: Tally(src) for src in sources}
    todo = scenes(args.quick)
    t_sim = 0.0
    for name, kw in todo:
        t0 = time.perf_counter()
        scan = simulate(n_points=args.n_points, noise=args.noise, mode=args.mode, **kw)
        t_sim += time.perf_counter() - t0
        truths = [stair_parameters_from_dict(d) for d in scan.truth["stairs"]]
        for src in sources:
            if src == "truth":
                labels = scan.cloud.attributes["label"]
            else:
                from scan2ifc.classify import classify_cloud

                t0 = time.perf_counter()
                labels = classify_cloud(scan.cloud, args.model).labels
                tallies[src].label_time += time.perf_counter() - t0
            tallies[src].run(name, scan.cloud, labels, truths, args.verbose)

    any_tally = next(iter(tallies.values()))
    scene_line = (f"{len(todo)} scenes ({args.mode.upper()}, noise {args.noise * 1000:.1f} mm, {args.n_points} points), "
                  f"{any_tally.counts['planes']['truth']} staircases, {any_tally.counts['planes']['negative_scenes']} without a stair; "
                  f"simulation {t_sim:.0f} s")
    for src, tally in tallies.items():
        what = ("ground-truth labels" if src == "truth"
                else f"classifier labels ({args.model or 'packaged model'}, {tally.label_time:.0f} s)")
        tally.table(f"{scene_line}\nlabels: {what}")
    if not args.no_stacked:
        stacked_table(args.quick, args.n_points, args.noise, args.mode)
    return 0


if __name__ == "__main__":
    sys.exit(main())

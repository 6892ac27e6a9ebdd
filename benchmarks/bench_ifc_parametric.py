"""Benchmark: the parametric IFC (types, constraints, materials) on every scene of the extraction benchmark.

Issue 20's "done when", scene by scene: for the scenes of
``benchmarks/bench_extraction.py`` (``--quick`` 14, else 33) and the four
samples, the stairs are extracted from the simulator's truth labels, cut at
the storeys, fitted (:func:`scan2ifc.design.fit.fit_template`), checked
against the stair codes (:func:`scan2ifc.rules.check_rules`) and written
(:func:`scan2ifc.ifc.write_ifc` with the check rows, as the pipeline does).
Each IFC is then read back and judged:

* types: one IfcStairType per distinct design (template and designed riser,
  going, width, nosing, waist, material), every stair, flight and landing
  typed (IfcStairType, IfcStairFlightType, IfcSlabType LANDING);
* constraints, read with ``ifcopenshell.util.constraint``: per stair, the
  DESIGNINTENT objectives counted against the template's JSON (its
  ``constraints`` plus every parameter with a range; a landing's only where
  the layout has a landing) and the CODECOMPLIANCE objectives' names against
  every rule of each code JSON asked for; every objective with at least one
  IfcMetric naming the property it bounds;
* a material (IfcRelAssociatesMaterial of its own) on every IfcElement;
* ``ifcopenshell.validate`` with the express rules: errors;
* the IDS ``templates/ids/scan2ifc_stair.ids`` with ifctester;
* web-ifc (``tests/webifc/check_ifc.mjs`` under node, when
  ``tests/webifc/node_modules/web-ifc`` is installed): geometry with
  triangles for every flight and landing.

The rule lists are read from the data files with ``json`` alone, not through
scan2ifc. A stair fitted to no template (``AS_MEASURED``) has no design file:
its design rules are the writer's generic ones (equal risers, storey height,
equal goings, equal widths, and landing width where it has landings).

    python benchmarks/bench_ifc_parametric.py --quick        # 14 scenes + 4 samples
    python benchmarks/bench_ifc_parametric.py                # 33 scenes + 4 samples
    python benchmarks/bench_ifc_parametric.py --quick --keep out/   # keep the IFCs
    python benchmarks/bench_ifc_parametric.py --no-samples --templates --only template-   # the 25 designs alone
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import ifcopenshell
import ifcopenshell.util.constraint
import ifcopenshell.util.element as ue
import ifcopenshell.validate
from bench_extraction import scenes

from scan2ifc.design.fit import AS_MEASURED, fit_template
from scan2ifc.design.templates import load_templates
from scan2ifc.ifc import write_ifc
from scan2ifc.ifc.parametric import stair_material
from scan2ifc.io import read
from scan2ifc.rules import check_rules, results_to_rows
from scan2ifc.stairs import extract_stairs
from scan2ifc.stairs.storeys import floor_levels, split_at_storeys
from scan2ifc.synth import simulate

REPO = Path(__file__).resolve().parents[1]
IDS = REPO / "templates" / "ids" / "scan2ifc_stair.ids"
WEBIFC = REPO / "tests" / "webifc"
SAMPLES = ("straight", "half_turn", "two_quarter_turn", "two_stairs")
CODES = ("neufert", "din18065-general", "ibc", "uk-k", "ada")


# --------------------------------------------------------------------------- the rule lists, from the data files
def design_rule_count(template: str, n_landings: int) -> int:
    """Design rules the template's JSON states: its constraints and the parameters with a range."""
    if template == AS_MEASURED:  # no design file: the writer's generic rules
        return 4 + (1 if n_landings else 0)
    tpl = json.loads((REPO / "templates" / "stairs" / f"{template.lower()}.json").read_text())
    has_landing = any(p["part"] == "landing" for p in tpl["layout"])
    ranges = [k for k, p in tpl["parameters"].items() if (p.get("min") is not None or p.get("max") is not None)
              and (has_landing or not k.startswith("landing_"))]
    return len(tpl["constraints"]) + len(ranges)


def code_rule_names(codes) -> set[str]:
    return {f"{c}.{r['id']}" for c in codes
            for r in json.loads((REPO / "templates" / "codes" / f"{c}.json").read_text())["rules"]}


# --------------------------------------------------------------------------- one scene
def models_of(cloud, labels):
    """Stairs as the pipeline writes them: extracted, cut at the storeys, fitted, code-checked."""
    parts = [p for s in extract_stairs(cloud, labels) for p in split_at_storeys(s, floor_levels(cloud, labels, s))]
    models = [fit_template(p) for p in parts]
    rows = [results_to_rows(check_rules(p, CODES, constraints=False)) for p in parts]
    return models, rows


def _design_key(m):
    straight = [fl for fl in m.flights if not fl.winder] or list(m.flights)
    s0 = straight[0]
    return (m.template, m.stair_type, m.turn, *(round(float(x), 4) for x in (m.flights[0].riser_height, s0.going,
                                                                              s0.width, s0.nosing, s0.waist)),
            stair_material(m))


def _errors(f) -> list[str]:
    lg = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(f, lg, express_rules=True)
    return [str(s.get("message", s))[:160] for s in lg.statements if s.get("level", "ERROR") in ("ERROR", "error")]


def _ids(f) -> list[str]:
    from ifctester import ids

    spec = ids.open(str(IDS))
    spec.validate(f)
    return [s.name for s in spec.specifications if not s.status]


def _webifc(path: Path, f) -> list[str] | None:
    """Flights and landings web-ifc gives no triangles (None when web-ifc is not installed)."""
    node = shutil.which("node")
    if node is None or not (WEBIFC / "node_modules" / "web-ifc").is_dir():
        return None
    run = subprocess.run([node, str(WEBIFC / "check_ifc.mjs"), str(path)], capture_output=True, text=True,
                         timeout=300, check=False)
    if run.returncode != 0:
        return [f"web-ifc failed: {run.stderr.strip()[:200]}"]
    seen = {int(k): v for k, v in json.loads(run.stdout).items()}
    return [f"{e.is_a()} {e.Name}" for e in f.by_type("IfcStairFlight") + f.by_type("IfcSlab")
            if seen.get(e.id(), {}).get("triangles", 0) <= 0]


def judge(path: Path, models, codes, webifc: bool) -> dict:
    """Everything the issue asks of one written IFC; ``problems`` empty when it all holds."""
    f = ifcopenshell.open(str(path))
    problems = []
    stairs = f.by_type("IfcStair")
    if len(stairs) != len(models):
        problems.append(f"{len(stairs)} IfcStair for {len(models)} models")
    designs = {_design_key(m) for m in models}
    stair_types = f.by_type("IfcStairType")
    if len(stair_types) != len(designs):
        problems.append(f"{len(stair_types)} IfcStairType for {len(designs)} designs")
    untyped = []
    for s in stairs:
        t = ue.get_type(s)
        if t is None or not t.is_a("IfcStairType"):
            untyped.append(s.Name)
    flights, landings = f.by_type("IfcStairFlight"), [s for s in f.by_type("IfcSlab") if s.PredefinedType == "LANDING"]
    if len(flights) != sum(len(m.flights) for m in models) or len(landings) != sum(len(m.landings) for m in models):
        problems.append(f"{len(flights)} flights / {len(landings)} landings written for "
                        f"{sum(len(m.flights) for m in models)} / {sum(len(m.landings) for m in models)}")
    for e in flights:
        t = ue.get_type(e)
        if t is None or not t.is_a("IfcStairFlightType"):
            untyped.append(e.Name)
    for e in landings:
        t = ue.get_type(e)
        if t is None or not t.is_a("IfcSlabType") or t.PredefinedType != "LANDING":
            untyped.append(e.Name)
    if untyped:
        problems.append(f"untyped: {', '.join(untyped)}")

    # constraints, per stair (each stair's objectives sit on it and its parts)
    want_code = code_rule_names(codes)
    n_obj = n_metric = 0
    by_name = {(s.Name, s.GlobalId): s for s in stairs}
    for m, s in zip(models, sorted(by_name.values(), key=lambda s: s.id())):
        objs = set(ifcopenshell.util.constraint.get_constraints(s))
        for part in ue.get_decomposition(s):
            objs |= set(ifcopenshell.util.constraint.get_constraints(part))
        objs = {o for o in objs if o.is_a("IfcObjective")}
        design = [o for o in objs if o.ObjectiveQualifier == "DESIGNINTENT"]
        code = {o.Name for o in objs if o.ObjectiveQualifier == "CODECOMPLIANCE"}
        want_design = design_rule_count(m.template, len(m.landings))
        if len(design) != want_design:
            problems.append(f"{s.Name}: {len(design)} design objectives for {want_design} rules of {m.template}")
        if code != want_code:
            missing, extra = sorted(want_code - code), sorted(code - want_code)
            problems.append(f"{s.Name}: code objectives missing {missing} extra {extra}")
        for o in objs:
            metrics = ifcopenshell.util.constraint.get_metrics(o)
            refs = [ifcopenshell.util.constraint.get_metric_reference(mt) for mt in metrics]
            if not metrics or not all(r and "." in r for r in refs) or any(mt.DataValue is None for mt in metrics):
                problems.append(f"{o.Name}: {len(metrics)} metrics, references {refs}")
            n_metric += len(metrics)
        n_obj += len(objs)
    if n_obj != len(f.by_type("IfcObjective")):
        problems.append(f"{len(f.by_type('IfcObjective'))} objectives in the file, {n_obj} on the stairs")

    no_material = [e.Name for e in f.by_type("IfcElement")
                   if not [r for r in e.HasAssociations if r.is_a("IfcRelAssociatesMaterial")]]
    if no_material:
        problems.append(f"no material: {', '.join(no_material)}")
    errors = _errors(f)
    if errors:
        problems.append(f"validate: {len(errors)} errors, first: {errors[0]}")
    ids_failed = _ids(f)
    if ids_failed:
        problems.append(f"IDS fails: {', '.join(ids_failed)}")
    unrendered = _webifc(path, f) if webifc else None
    if unrendered:
        problems.append(f"web-ifc renders no {', '.join(unrendered)}")
    return dict(stairs=len(stairs), designs=len(designs), stair_types=len(stair_types), flights=len(flights),
                landings=len(landings), untyped=len(untyped), objectives=n_obj, metrics=n_metric,
                no_material=len(no_material), errors=len(errors), ids="fail" if ids_failed else "pass",
                webifc="n/a" if unrendered is None else ("fail" if unrendered else "ok"), problems=problems,
                templates=sorted({m.template for m in models}))


# --------------------------------------------------------------------------- main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="14 scenes instead of 33")
    ap.add_argument("--n-points", type=int, default=500_000)
    ap.add_argument("--noise", type=float, default=0.003)
    ap.add_argument("--no-samples", action="store_true", help="leave out the four sample scans")
    ap.add_argument("--no-webifc", action="store_true", help="do not open the IFCs with web-ifc")
    ap.add_argument("--keep", default=None, help="folder to keep the written IFCs in (default: a temporary one)")
    ap.add_argument("--schema", default="IFC4", choices=("IFC4", "IFC4X3"), help="schema written (default IFC4)")
    ap.add_argument("--templates", action="store_true", help="also every design of templates/stairs, built at its defaults")
    ap.add_argument("--only", default=None, help="only the scenes whose name contains this")
    args = ap.parse_args(argv)

    out = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_ifc_parametric_"))
    out.mkdir(parents=True, exist_ok=True)
    todo = [(name, "scene", kw) for name, kw in scenes(args.quick)]
    if not args.no_samples:
        todo += [(f"sample-{s}", "sample", REPO / "samples" / f"{s}.laz") for s in SAMPLES]
    if args.templates:  # every design built as it stands (the winders, which no scene has, among them)
        todo += [(f"template-{n}", "template", n) for n in sorted(load_templates())]
    if args.only:
        todo = [t for t in todo if args.only in t[0]]
    w = max([len(t[0]) for t in todo] + [20]) + 2  # the scene column
    webifc = not args.no_webifc and shutil.which("node") is not None and (WEBIFC / "node_modules" / "web-ifc").is_dir()
    print(f"{args.schema}, codes requested: {', '.join(CODES)}; IFCs in {out}; web-ifc {'on' if webifc else 'not installed / off'}")
    print(f"{'scene':<{w}}{'stairs':>7}{'designs':>8}{'types':>6}{'flights':>8}{'landings':>9}{'untyped':>8}"
          f"{'obj':>5}{'metrics':>8}{'no mat':>7}{'errors':>7}{'IDS':>6}{'web-ifc':>8}  result / templates")
    failures, no_stair, t0 = [], 0, time.perf_counter()
    for name, kind, what in todo:
        if kind == "scene":
            scan = simulate(n_points=args.n_points, noise=args.noise, **what)
            cloud, truth = scan.cloud, scan.truth["stairs"]
        elif kind == "sample":
            cloud = read(what)
            truth = json.loads(what.with_suffix(".truth.json").read_text())["stairs"]
        if kind == "template":
            models = [load_templates()[what].build(handrail_height=0.9, name=what)]
            rows, truth = [results_to_rows(check_rules(models[0], CODES, constraints=False))], []
        else:
            models, rows = models_of(cloud, cloud.attributes["label"])
        if not models:  # the pipeline writes no IFC without a stair (exit 3)
            no_stair += 1
            negative = kind == "scene" and what.get("stair_type") == "none"
            print(f"{name:<{w}}{0:>7}  no stair found, no IFC written{'' if negative else '  (a stair was expected!)'}")
            if not negative:
                failures.append((name, ["no stair extracted"]))
            continue
        path = out / f"{name}.ifc"
        write_ifc(models, path, checks=rows, guid_seed=name, schema=args.schema)
        r = judge(path, models, CODES, webifc)
        materials = sorted({stair_material(m) for m in models})
        # the material follows the measured construction: say where the measurement missed the truth's
        open_truth = sum(any(fl.get("open_risers") for fl in t["flights"]) for t in truth)
        open_written = sum(stair_material(m) == "steel" for m in models)
        note = "" if open_truth == open_written else (f"  note: {open_truth} stair(s) with open risers in the truth, "
                                                      f"{open_written} measured so (material from the measurement)")
        print(f"{name:<{w}}{r['stairs']:>7}{r['designs']:>8}{r['stair_types']:>6}{r['flights']:>8}{r['landings']:>9}"
              f"{r['untyped']:>8}{r['objectives']:>5}{r['metrics']:>8}{r['no_material']:>7}{r['errors']:>7}"
              f"{r['ids']:>6}{r['webifc']:>8}  {'pass' if not r['problems'] else 'FAIL'} {','.join(r['templates'])} ({'/'.join(materials)}){note}",
              flush=True)
        for p in r["problems"]:
            print(f"    {p}")
        if r["problems"]:
            failures.append((name, r["problems"]))
    if not args.keep:
        shutil.rmtree(out, ignore_errors=True)
    print()
    print(f"{len(todo)} scenes ({no_stair} without a stair, no IFC), {time.perf_counter() - t0:.0f} s: "
          + ("all pass" if not failures else f"{len(failures)} fail: {', '.join(n for n, _ in failures)}"))
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())

"""How long `scan2ifc check` takes to read and check the stairs of third-party IFC files.

Baseline, measured in the same run: tessellating the whole model with
``ifcopenshell.geom.iterator`` (what a reader that does not pick the stair
elements would pay). Ours tessellates only IfcStair / IfcStairFlight / landing
IfcSlab / railing bodies. Run: ``python benchmarks/bench_check_ifc.py [FILE.ifc ...]``
(default: the four public models in ../shared/data).
"""

from __future__ import annotations

import multiprocessing
import sys
import time
from pathlib import Path

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
DEFAULT = [
    DATA / "web-ifc-tests" / "duplex.ifc",
    DATA / "web-ifc-tests" / "Office_A_20110811.ifc",
    DATA / "bimserver-testfiles" / "Jesse.1.ifc",
    DATA / "bimserver-testfiles" / "AC11-Institute-Var-2-IFC.ifc",
]


def whole_model(path: Path) -> tuple[float, int]:
    import ifcopenshell
    import ifcopenshell.geom

    t0 = time.perf_counter()
    f = ifcopenshell.open(str(path))
    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    it = ifcopenshell.geom.iterator(settings, f, 1)
    n = 0
    if it.initialize():
        while True:
            it.get()
            n += 1
            if not it.next():
                break
    return time.perf_counter() - t0, n


def ours(path: Path) -> tuple[float, float, int]:
    from scan2ifc.ifc.read import read_ifc_stairs
    from scan2ifc.rules import check_rules

    t0 = time.perf_counter()
    records = read_ifc_stairs(path)
    t1 = time.perf_counter()
    n = sum(len(check_rules(r, ["neufert", "din18065-general", "din18065-housing", "ibc", "ada", "uk-k"]))
            for r in records)
    return t1 - t0, time.perf_counter() - t1, n


def main(paths) -> int:
    paths = [Path(p) for p in paths] or [p for p in DEFAULT if p.is_file()]
    if not paths:
        print("no IFC files (give paths, or put ../shared/data beside the repository)")
        return 1
    print(f"{'file':32s} {'whole model':>12s} {'elements':>9s} {'read stairs':>12s} {'check':>8s} {'results':>8s} {'speed-up':>9s}")
    for p in paths:
        base, n_el = whole_model(p)
        read, check, n_res = ours(p)
        print(f"{p.name:32s} {base:11.2f}s {n_el:9d} {read:11.2f}s {check:7.3f}s {n_res:8d} {base / read:8.1f}x")
    print(f"({multiprocessing.cpu_count()} CPUs; one thread each; times include opening the file)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

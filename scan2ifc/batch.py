"""Many scans at once on Dask: one task per scan, one scan at a time per worker.

A local cluster is started by default; ``scheduler="tcp://host:port"`` uses an
existing one (every worker there needs scan2ifc installed and the scan and
output folders on a shared file system). Each scan writes ``<name>.ifc`` (and
the exports asked for) into the output folder, atomically, then a small
``<name>.result.json``; a re-run skips every scan whose result file is newer
than the scan and whose outputs all exist (resumable). A scan that fails, or
whose worker dies, is reported in ``summary.csv`` / ``summary.json`` and does
not stop the batch.

Example
-------
>>> from scan2ifc.batch import run_batch                       # doctest: +SKIP
>>> summary = run_batch(["scans/"], "out/", workers=2)
>>> [row["status"] for row in summary.rows]
"""

from __future__ import annotations

import csv
import glob
import hashlib
import io
import json
import logging
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .atomic import write_text
from .errors import NoStairFound, ParameterError, ReadError, Scan2IfcError, WriteError
from .outputs import check_outputs
from .progress import report as report_progress

log = logging.getLogger(__name__)

SUMMARY_FIELDS = (
    "scan", "status", "stairs", "stair_type", "flights", "risers", "riser_height", "going", "width",
    "checks_failed", "checks_indeterminate", "points", "seconds", "outputs", "error",
)


def find_scans(inputs: Sequence[str | os.PathLike]) -> list[Path]:
    """Expand folders (every supported point-cloud file inside, not recursive) and glob patterns."""
    from .io import supported_extensions

    exts = {e.lower() for e in supported_extensions()}
    found: list[Path] = []
    for item in inputs:
        item = str(item)
        p = Path(item)
        if p.is_dir():
            found += sorted(q for q in p.iterdir() if q.is_file() and q.suffix.lower() in exts)
        elif any(c in item for c in "*?["):
            found += sorted(Path(q) for q in glob.glob(item) if Path(q).is_file())
        else:
            found.append(p)  # a missing file is reported per scan, not as a batch error
    seen, unique = set(), []
    for p in found:
        key = str(p.resolve())
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


def output_stem(scan: Path, all_scans: Sequence[Path]) -> str:
    """The scan's file stem; a short hash of its path is added when two scans share a stem."""
    same = [s for s in all_scans if s.stem == scan.stem]
    if len(same) <= 1:
        return scan.stem
    return f"{scan.stem}-{hashlib.sha1(str(scan.resolve()).encode()).hexdigest()[:6]}"


def _planned_outputs(outdir: Path, stem: str, xlsx: bool, dyn: bool, report: bool) -> dict[str, Path]:
    out = {"ifc": outdir / f"{stem}.ifc"}
    if xlsx or dyn:
        out["xlsx"] = outdir / f"{stem}.xlsx"
    if dyn:
        out["dyn"] = outdir / f"{stem}.dyn"
    if report:
        out["report"] = outdir / f"{stem}.html"
    return out


def is_complete(scan: Path, result_file: Path) -> bool:
    """True when a previous run finished this scan: result file newer than the scan, outputs present."""
    try:
        if result_file.stat().st_mtime < scan.stat().st_mtime:
            return False
        row = json.loads(result_file.read_text())
    except (OSError, ValueError):
        return False
    if row.get("status") not in ("ok", "no_stair"):
        return False  # failures are retried
    outputs = [o for o in str(row.get("outputs", "")).split(";") if o]
    return all((result_file.parent / o).exists() for o in outputs)


def process_scan(scan: str, outdir: str, stem: str, options: Mapping[str, Any]) -> dict:
    """Run the pipeline on one scan (in a worker); never raises: the row says what happened."""
    from .pipeline import run_pipeline

    t0 = time.perf_counter()
    out = Path(outdir)
    planned = _planned_outputs(out, stem, options.get("xlsx", False), options.get("dyn", False), options.get("report", False))
    row: dict[str, Any] = {"scan": scan, "status": "ok", "error": ""}
    try:
        result = run_pipeline(
            scan,
            planned["ifc"],
            config=options.get("config"),
            xlsx=planned.get("xlsx"),
            dyn=planned.get("dyn"),
            report=planned.get("report"),
            units=options.get("units"),
        )
        row.update(_summarise(result))
        row["outputs"] = ";".join(Path(p).name for p in result.outputs.values())
    except NoStairFound as exc:
        row.update(status="no_stair", error=str(exc), stairs=0, outputs="")
    except Scan2IfcError as exc:
        row.update(status="failed", error=str(exc), outputs="")
    except Exception as exc:  # a bug must not stop the batch
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}", outputs="")
    row["seconds"] = round(time.perf_counter() - t0, 3)
    write_text(out / f"{stem}.result.json", json.dumps(row, indent=2))
    return row


def _summarise(result) -> dict:
    flights = [f for p in result.stairs for f in p.flights]
    statuses = [getattr(r, "status", None) or r.get("status") for checks in result.checks for r in checks]
    mean = lambda xs: round(sum(xs) / len(xs), 4) if xs else None  # noqa: E731
    return {
        "stairs": len(result.stairs),
        "stair_type": ";".join(m.stair_type for m in result.models),
        "flights": len(flights),
        "risers": sum(f.risers for f in flights),
        "riser_height": mean([f.riser_height.value for f in flights]),
        "going": mean([f.going.value for f in flights]),
        "width": mean([f.width.value for f in flights]),
        "checks_failed": statuses.count("fail"),
        "checks_indeterminate": statuses.count("indeterminate"),
        "points": result.point_count,
    }


@dataclass(frozen=True)
class BatchSummary:
    rows: tuple[dict, ...]
    seconds: float
    workers: int
    dashboard: str | None = None
    skipped: int = 0
    files: Mapping[str, str] = field(default_factory=dict)

    @property
    def failed(self) -> int:
        return sum(r["status"] == "failed" for r in self.rows)


def run_batch(
    inputs: Sequence[str | os.PathLike],
    outdir: str | os.PathLike,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    memory_limit: str = "auto",
    config: str | os.PathLike | None = None,
    xlsx: bool = False,
    dyn: bool = False,
    report: bool = False,
    resume: bool = True,
    units: str | None = None,
) -> BatchSummary:
    """Process every scan in ``inputs`` on Dask and write ``summary.csv`` / ``summary.json``.

    Parameters
    ----------
    inputs : folders, files or glob patterns
    outdir : folder for the outputs (created)
    scheduler : address of an existing Dask scheduler (``tcp://host:port``); None starts a local cluster
    workers : worker processes of the local cluster (default: the CPU count); one scan at a time each
    memory_limit : per-worker memory limit of the local cluster (Dask syntax, e.g. ``"6GB"``)
    config : pipeline.toml passed to every scan
    xlsx, dyn, report : also write these exports per scan
    resume : skip scans already complete in ``outdir``
    units : unit of every scan's coordinates (default: the config's, ``auto``)

    Raises
    ------
    WriteError
        (before any work) an output of some scan would overwrite an input, or the folder takes no files.
    """
    import dask.distributed  # noqa: F401  (without dask the batch fails before it makes any folder)

    scans = find_scans(inputs)
    if not scans:
        raise ReadError(f"{', '.join(map(str, inputs))}: no point-cloud files found")
    if workers is not None and workers < 1:
        raise ParameterError(f"The 'workers' parameter of run_batch must be an int in [1, inf). Got {workers!r} instead.")
    out = Path(outdir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WriteError(f"{out}: cannot write: {exc.strerror or exc}") from None
    _check_batch_outputs(scans, out, config, xlsx=xlsx, dyn=dyn, report=report)
    options = {"config": str(config) if config else None, "xlsx": xlsx, "dyn": dyn, "report": report, "units": units}
    t0 = time.perf_counter()
    rows, todo = _finished_scans(scans, out, resume)
    skipped = len(rows)
    client, cluster = _dask_client(scheduler, workers, memory_limit)
    dashboard = getattr(client, "dashboard_link", None)
    if dashboard:
        log.warning("Dask dashboard: %s", dashboard)
    try:
        nworkers = len(client.scheduler_info().get("workers", {})) or (workers or 1)
        _process_on_dask(client, todo, out, options, rows, skipped=skipped, total=len(scans))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    ordered = tuple(rows[str(s)] for s in scans)
    files = _write_summaries(out, ordered)
    return BatchSummary(ordered, time.perf_counter() - t0, nworkers, dashboard, skipped, files)


def _check_batch_outputs(scans: Sequence[Path], out: Path, config, *, xlsx: bool, dyn: bool, report: bool) -> None:
    """Refuse, before any work, a batch whose outputs would overwrite an input or each other."""
    planned = [("-o", out / name) for name in ("summary.csv", "summary.json")]
    for scan in scans:
        stem = output_stem(scan, scans)
        planned += [(f"-o ({scan.name})", p) for p in _planned_outputs(out, stem, xlsx, dyn, report).values()]
        planned.append((f"-o ({scan.name})", out / f"{stem}.result.json"))
    check_outputs([*scans, config], planned)


def _finished_scans(scans: Sequence[Path], out: Path, resume: bool) -> tuple[dict[str, dict], list[tuple[Path, str]]]:
    """The rows of the scans a previous run finished (when resuming) and the (scan, stem) pairs still to do."""
    rows: dict[str, dict] = {}
    todo = []
    for scan in scans:
        stem = output_stem(scan, scans)
        result_file = out / f"{stem}.result.json"
        if resume and scan.exists() and is_complete(scan, result_file):
            row = json.loads(result_file.read_text())
            row["skipped"] = True
            rows[str(scan)] = row
        else:
            todo.append((scan, stem))
    return rows, todo


def _dask_client(scheduler: str | None, workers: int | None, memory_limit: str):
    """A client of the scheduler at ``scheduler``, or of a new local cluster (returned too, to be closed)."""
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        n = workers or os.cpu_count() or 1
        cluster = LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, memory_limit=memory_limit,
            dashboard_address=":0", silence_logs=logging.ERROR,
        )
        client = Client(cluster)
    return client, cluster


def _process_on_dask(client, todo: Sequence[tuple[Path, str]], out: Path, options: Mapping[str, Any],
                     rows: dict[str, dict], *, skipped: int, total: int) -> None:
    """One task per scan still to do; each scan's row goes into ``rows`` as it finishes."""
    from dask.distributed import as_completed


    futures = {}
    for scan, stem in todo:
        fut = client.submit(process_scan, str(scan), str(out), stem, options, key=f"scan-{stem}", pure=False, retries=0)
        futures[fut] = (scan, stem)
    done = 0
    report_progress("batch", skipped, total)
    for fut in as_completed(list(futures)):
        scan, stem = futures[fut]
        try:
            row = fut.result()
        except Exception as exc:  # the worker died (segfault, out of memory): KilledWorker and the like
            row = {"scan": str(scan), "status": "failed", "error": f"worker lost: {type(exc).__name__}: {exc}", "outputs": ""}
        rows[str(scan)] = row
        done += 1
        report_progress("batch", skipped + done, total)


def _write_summaries(out: Path, rows: Sequence[dict]) -> dict[str, str]:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(SUMMARY_FIELDS) + ["skipped"], extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in list(SUMMARY_FIELDS) + ["skipped"]})
    write_text(out / "summary.csv", buf.getvalue())
    write_text(out / "summary.json", json.dumps({"scans": list(rows)}, indent=2))
    return {"csv": str(out / "summary.csv"), "json": str(out / "summary.json")}

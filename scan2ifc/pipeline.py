"""The whole pipeline, scan to IFC, in one call.

    read -> (units, level) -> classify (features + model) -> extract -> storeys -> fit -> checks -> IFC (+ exports)

A stair climbing through several storeys is cut at each storey level into one
stair per storey pair before the fit (:mod:`scan2ifc.stairs.storeys`). The code
checks judge the measured stair with its uncertainty; the model checks
(``model.*``) judge the fitted design, and one that fails is a fit warning
(:attr:`PipelineResult.fit_checks`, :attr:`StairModel.warnings`), never a
stair-code failure.

Every stage's settings come from one configuration whose sections are exactly
the keyword arguments of the stage functions (like PDAL's stage options): the
``[extract]`` section of a ``pipeline.toml`` is passed to
:func:`scan2ifc.stairs.extract_stairs`, and so on. :func:`default_config`
reads the defaults off the functions' signatures, so a setting has one name
everywhere and ``scan2ifc config --print`` can never drift from the code.

Example
-------
>>> from scan2ifc import run_pipeline                      # doctest: +SKIP
>>> result = run_pipeline("samples/straight.laz", "stair.ifc")
>>> result.stairs[0].flights[0].risers
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import json
import logging
import os
import resource
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ._jit import notice_if_cold
from .atomic import staged, staged_file, write_text
from .errors import NoStairFound, ParameterError, ReadError
from .io.units import UNIT_SCALE, convert_units, unit_hint  # noqa: F401  (re-exported: the units section moved to io)
from .progress import timed
from .types import SCHEMA_VERSION, PointCloud, StairModel, StairParameters, to_dict

log = logging.getLogger(__name__)

#: section name -> (module, function, number of leading positional inputs that are data, not settings)
STAGES: dict[str, tuple[str, str]] = {
    "read": ("scan2ifc.io", "read"),
    "level": ("scan2ifc.stairs", "level_cloud"),
    "classify": ("scan2ifc.classify", "classify_cloud"),
    "extract": ("scan2ifc.stairs", "extract_stairs"),
    "storeys": ("scan2ifc.stairs.storeys", "split_at_storeys"),
    "fit": ("scan2ifc.design.fit", "fit_template"),
    "check": ("scan2ifc.rules", "check_rules"),
    "ifc": ("scan2ifc.ifc", "write_ifc"),
    "tile": ("scan2ifc.tiling", "classify_tiled"),
}

#: settings of the pipeline itself (not of one stage)
PIPELINE_DEFAULTS: dict[str, Any] = {
    "units": "auto",  # m, cm, mm, ft, in, or auto (millimetre/centimetre scans detected by extent)
    "level": True,  # estimate the up direction and level the cloud before classifying
    "seed": 0,
    "model": "",  # classifier model file; empty = the shipped default
    # when the classifier labels no staircase, search the geometry alone for stepped surfaces: a scan of
    # only a stair (an RGB-D frame, a cropped cloud) has no walls or floors to learn the context from
    "geometry_fallback": True,
    # a single depth-camera frame (all points in one field of view from the sensor at the origin) is
    # searched by geometry alone: the classifier's context features (height under the ceiling, free
    # space above and below) need a room, and a frame sees a fragment of one
    "frames_by_geometry": True,
    # a scan file with more points than this is read, levelled and classified tile by tile (see
    # docs/tiling.md and the [tile] section); 0 never tiles. 30 M keeps an untiled run under ~6 GB.
    "tile_above": 30_000_000,
}


# settings the pipeline passes itself (data, or chosen per run) and that the config must not set
_RESERVED = {
    "read": {"path", "units"},
    "level": {"cloud", "labels"},
    "classify": {"cloud", "model"},
    "extract": {"cloud", "labels"},
    "storeys": {"params", "storey_levels"},
    "fit": {"params", "template"},
    "check": {"stair"},
    "ifc": {"models", "path", "checks", "guid_seed", "deviations"},
    "tile": {"scan", "model", "units", "level", "level_options", "classify_options", "read_options"},
}


def _stage(section: str):
    module, name = STAGES[section]
    return getattr(importlib.import_module(module), name)


def stage_defaults(section: str) -> dict[str, Any]:
    """The keyword settings of one stage and their defaults, read from its signature."""
    func = _stage(section)
    out = {}
    for p in inspect.signature(func).parameters.values():
        if p.kind in (p.VAR_KEYWORD, p.VAR_POSITIONAL) or p.default is p.empty:
            continue
        if p.name in _RESERVED.get(section, ()):
            continue
        out[p.name] = p.default
    return out


def default_config() -> dict[str, dict[str, Any]]:
    """The full default configuration: ``{"pipeline": {...}, "<stage>": {...}, ...}``."""
    cfg = {"pipeline": dict(PIPELINE_DEFAULTS)}
    for section in STAGES:
        cfg[section] = stage_defaults(section)
    return cfg


def load_config(path: str | os.PathLike | None = None, overrides: Mapping[str, Mapping] | None = None) -> dict:
    """Defaults, updated by a ``pipeline.toml`` and then by ``overrides``; unknown keys are errors."""
    cfg = default_config()
    layers = []
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise ReadError(f"{path}: no such configuration file")
        if sys.version_info >= (3, 11):
            import tomllib
        else:  # pragma: no cover
            import tomli as tomllib
        try:
            layers.append((str(path), tomllib.loads(path.read_text(encoding="utf-8"))))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ReadError(f"{path}: not a valid TOML file ({exc})") from None
    if overrides:
        layers.append(("overrides", overrides))
    for origin, layer in layers:
        for section, values in layer.items():
            if section not in cfg:
                raise ParameterError(
                    f"{origin}: unknown section [{section}]; known sections: {', '.join(cfg)}"
                )
            if not isinstance(values, Mapping):
                raise ParameterError(f"{origin}: [{section}] must be a table of settings")
            for key, value in values.items():
                if key not in cfg[section]:
                    raise ParameterError(
                        f"{origin}: unknown setting {key!r} in [{section}]; known: {', '.join(cfg[section]) or '(none)'}"
                    )
                default = cfg[section][key]
                if isinstance(default, tuple) and isinstance(value, list):
                    value = tuple(value)
                cfg[section][key] = value
    return cfg


def _toml_value(v) -> str | None:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        items = [_toml_value(x) for x in v]
        if any(i is None for i in items):
            return None
        return "[" + ", ".join(items) + "]"
    return None


def config_to_toml(cfg: Mapping[str, Mapping[str, Any]]) -> str:
    """Render a configuration as TOML; settings without a TOML form (None) are shown commented out."""
    lines = ["# scan2ifc pipeline configuration: each section holds the keyword arguments of one stage", ""]
    for section, values in cfg.items():
        module, name = STAGES.get(section, ("scan2ifc.pipeline", "run_pipeline"))
        lines.append(f"[{section}]  # {module}.{name}" if section in STAGES else f"[{section}]")
        for key, value in values.items():
            text = _toml_value(value)
            lines.append(f"{key} = {text}" if text is not None else f"# {key} = (not set)")
        lines.append("")
    return "\n".join(lines)


# --------------------------------------------------------------------------- result
@dataclass(frozen=True)
class PipelineResult:
    """What :func:`run_pipeline` found and wrote."""

    source: str
    point_count: int
    stairs: tuple[StairParameters, ...]
    models: tuple[StairModel, ...]
    checks: tuple[tuple[Any, ...], ...]
    timings: Mapping[str, float]
    peak_memory_mb: float
    outputs: Mapping[str, str] = field(default_factory=dict)
    rotation: Any = None
    merge: Any = None  # scan2ifc.ifc.merge.MergeResult of an ``into`` run
    deviations: tuple[Any, ...] = ()  # per model, a scan2ifc.deviation.StairDeviation
    #: per stair, the model checks (``model.*``) of the fitted design: a failure says the fit is wrong
    fit_checks: tuple[tuple[Any, ...], ...] = ()


def _peak_rss_mb() -> float:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 1024.0 if sys.platform != "darwin" else peak / 1024.0 / 1024.0


def scan_fingerprint(cloud: PointCloud) -> str:
    """A content hash of the scan's coordinates: the seed of the IFC's GlobalIds."""
    h = hashlib.blake2b(digest_size=16)
    xyz = np.ascontiguousarray(cloud.xyz)
    step = 1 << 20
    for i in range(0, len(xyz), step):
        h.update(xyz[i : i + step].tobytes())
    return h.hexdigest()


def _check_kwargs(cfg, codes):
    kw = dict(cfg["check"])
    if codes:
        kw["codes"] = tuple(codes)
    return kw


def _split_storeys(stairs, cloud, labels, cfg) -> tuple[StairParameters, ...]:
    """Every stair cut at the storey levels of the floors beside its stairwell (labels needed)."""
    from .stairs.storeys import floor_levels

    split = _stage("storeys")
    out = []
    for p in stairs:
        levels = floor_levels(cloud, labels, p) if labels is not None else ()
        out.extend(split(p, levels, **cfg["storeys"]))
    return tuple(out)


def _check_stairs(stairs, models, cfg, codes):
    """Code checks of each measured stair, model checks of each fitted design, and the models
    with a warning for every failed model check (the fit is wrong there, not the stair)."""
    check = _stage("check")
    kw = _check_kwargs(cfg, codes)
    names = kw.pop("codes", ())
    names = [names] if isinstance(names, str) else list(names)
    # "model" among the codes asks for the model checks, which judge the design, not the stair
    want_model = kw.pop("constraints", True) or any(getattr(c, "id", c) == "model" for c in names)
    code_sets = [c for c in names if getattr(c, "id", c) != "model"]
    checks, fit_checks, out = [], [], []
    for p, m in zip(stairs, models):
        checks.append(tuple(check(p, code_sets, constraints=False, **kw)) if code_sets else ())
        fc = tuple(check(m, ["model"], constraints=False, **kw)) if want_model else ()
        fit_checks.append(fc)
        failed = [r for r in fc if r.status == "fail"]
        if failed:
            notes = tuple(f"model check {r.rule_id} failed: {r.message}" for r in failed)
            log.warning("%s: the fitted design fails %s", m.name or m.template, "; ".join(notes))
            m = replace(m, warnings=tuple(m.warnings) + notes)
        out.append(m)
    return tuple(checks), tuple(fit_checks), tuple(out)


@staged()  # every output appears, or none is replaced: the renames wait for the end of the run
def run_pipeline(
    scan: str | os.PathLike | PointCloud,
    output: str | os.PathLike | None = None,
    *,
    config: str | os.PathLike | Mapping | None = None,
    model: str | os.PathLike | None = None,
    template: str | None = None,
    codes: Sequence[str] | None = None,
    units: str | None = None,
    seed: int | None = None,
    xlsx: str | os.PathLike | None = None,
    dyn: str | os.PathLike | None = None,
    json_path: str | os.PathLike | None = None,
    report: str | os.PathLike | None = None,
    read_options: Mapping[str, Any] | None = None,
    bcf: str | os.PathLike | None = None,
    into: str | os.PathLike | None = None,
    deviation: str | os.PathLike | None = None,
    report_timings: bool = False,
) -> PipelineResult:
    """Scan to IFC: read, level, classify, extract, fit, check, write.

    Parameters
    ----------
    scan : path of a point cloud in any supported format, or a PointCloud
    output : path of the IFC to write (None: write nothing, just return)
    config : path of a pipeline.toml, or a mapping of sections (see :func:`load_config`)
    model : classifier model file (default: the one shipped in the package)
    template : force a stair template by name or file
    codes : stair-code rule sets to check (default: the [check] section)
    units : unit of the scan's coordinates (default: the [pipeline] section, ``auto``)
    seed : seed for everything random
    xlsx, dyn, json_path, report : optional exports (written together at the end, or none of them)
    report_timings : put the run-time table into the HTML report (which then differs from run to run)
    bcf : BCF file of the failing and indeterminate checks, about the elements of ``output``
    into : an existing IFC model: ``output`` is then that model with the stairs added
        (see :func:`scan2ifc.ifc.merge.merge_into`; a stair it already has is reported, not added)
    deviation : path of a point cloud (.laz, .ply, ...) to write the stair points to, with
        their signed distance to the model as a ``deviation`` field (see :mod:`scan2ifc.deviation`)

    Raises
    ------
    NoStairFound
        when no staircase is found; nothing is written then.
    """
    cfg = _run_config(config, output=output, into=into, bcf=bcf, units=units, seed=seed, model=model)
    timings: dict[str, float] = {}
    scanned = _scan(scan, cfg, read_options, timings)
    cloud, labels, source = scanned.cloud, scanned.labels, scanned.source
    stairs = _stairs_of(scanned, cfg, timings)
    found = _design_and_check(stairs, cloud=cloud, labels=labels, source=source, template=template, cfg=cfg,
                              codes=codes, timings=timings)
    outputs: dict[str, str] = {}

    with timed("write", timings):
        merged = _write_outputs(found, cfg, outputs, scan_seed=scan_fingerprint(cloud) if output is not None else "",
                                output=output, into=into, bcf=bcf, json_path=json_path, deviation=deviation,
                                xlsx=xlsx, dyn=dyn)
    result = PipelineResult(
        source=source, point_count=scanned.point_count, stairs=found.stairs, models=found.models,
        checks=found.checks, timings=timings, peak_memory_mb=_peak_rss_mb(), outputs=outputs,
        rotation=scanned.rotation, merge=merged, deviations=found.deviations, fit_checks=found.fit_checks,
    )
    if report is not None:
        _write_report(report, found, timings if report_timings else None, timings, outputs)
    return result


def _run_config(config, *, output, into, bcf, units, seed, model) -> dict:
    """The run's settings: the configuration with the call's own over it; seeds the global random state."""
    for name, value in (("into", into), ("bcf", bcf)):
        if value is not None and output is None:
            raise ParameterError(f"The {name!r} parameter of run_pipeline needs an output IFC file. Got output=None instead.")
    cfg = load_config(config, None) if not isinstance(config, Mapping) else load_config(None, config)
    pipe = cfg["pipeline"]
    if units is not None:
        pipe["units"] = units
    if seed is not None:
        pipe["seed"] = seed
    if model is not None:
        pipe["model"] = str(model)
    np.random.seed(int(pipe["seed"]) & 0xFFFFFFFF)  # only for third-party code that draws from the global state
    return cfg


@dataclass(frozen=True)
class _Scanned:
    """The levelled (and, but for a camera frame, classified) cloud; ``tiled`` when it went the tiled path."""

    cloud: PointCloud
    labels: Any
    rotation: Any
    source: str
    point_count: int
    tiled: bool


def _scan(scan, cfg, read_options, timings) -> _Scanned:
    pipe = cfg["pipeline"]
    declared = 0 if isinstance(scan, PointCloud) else _declared_points(scan, read_options)
    if _tiles_needed(declared, pipe["tile_above"], scan, read_options):
        from .classify import load_default_model, load_model
        from .tiling import classify_tiled

        clf = load_model(pipe["model"]) if pipe["model"] else load_default_model()
        tiled = classify_tiled(scan, clf, units=pipe["units"], level=pipe["level"], level_options=cfg["level"],
                               classify_options={k: v for k, v in cfg["classify"].items() if k != "proba"},
                               read_options={**cfg["read"], **dict(read_options or {})}, **cfg["tile"])
        timings.update(tiled.timings)
        cloud, labels, rotation = tiled.cloud, tiled.labels, tiled.rotation
        source = str(scan)
        log.info("%s: %d points in %d tiles; %d kept around the stairwells", source, tiled.point_count,
                 tiled.tiles, len(cloud))
        return _Scanned(cloud=cloud, labels=labels, rotation=rotation, source=source,
                        point_count=tiled.point_count, tiled=True)
    cloud, labels, rotation, source = _read_level_classify(scan, cfg, pipe, read_options, timings)
    return _Scanned(cloud=cloud, labels=labels, rotation=rotation, source=source, point_count=len(cloud), tiled=False)


def _stairs_of(scanned: _Scanned, cfg, timings) -> tuple[StairParameters, ...]:
    """The measured stairs, cut at the storeys; the geometry alone where the classifier found none."""

    cloud, labels, source = scanned.cloud, scanned.labels, scanned.source
    with timed("extract", timings):
        if labels is None:
            stairs = _by_geometry(cloud, cfg)
        else:
            stairs = tuple(_stage("extract")(cloud, labels, **cfg["extract"]))
            if not stairs and cfg["pipeline"]["geometry_fallback"] and not scanned.tiled:
                log.info("%s: the classifier found no staircase; searching the geometry alone", source)
                stairs = _by_geometry(cloud, cfg)
    if not stairs:
        raise NoStairFound(f"{source}: no staircase found in {scanned.point_count:,} points{unit_hint(cloud)}")
    with timed("storeys", timings):
        stairs = _split_storeys(stairs, cloud, labels, cfg)
    return stairs


@dataclass(frozen=True)
class _Found:
    """What the run measured, designed and checked: what every output is written from."""

    cloud: PointCloud
    labels: Any
    source: str
    stairs: tuple[StairParameters, ...]
    models: tuple[StairModel, ...]
    checks: tuple[tuple[Any, ...], ...]
    fit_checks: tuple[tuple[Any, ...], ...]
    deviations: tuple[Any, ...]


def _design_and_check(stairs, *, cloud, labels, source, template, cfg, codes, timings) -> _Found:
    from .deviation import stair_deviations

    fit = _stage("fit")
    with timed("fit", timings):
        models = tuple(fit(p, template, **cfg["fit"]) for p in stairs)

    with timed("check", timings):
        checks, fit_checks, models = _check_stairs(stairs, models, cfg, codes)
    _warn_implausible(stairs, source)

    with timed("deviation", timings):
        deviations = stair_deviations(cloud.xyz, labels, models)
    return _Found(cloud=cloud, labels=labels, source=source, stairs=stairs, models=models, checks=checks,
                  fit_checks=fit_checks, deviations=deviations)


def _write_outputs(found: _Found, cfg, outputs: dict[str, str], *, scan_seed: str, output, into, bcf, json_path,
                   deviation, xlsx, dyn):
    """Every file asked for (recorded in ``outputs``); the MergeResult of an ``into`` run, else None."""
    models, checks, deviations = found.models, found.checks, found.deviations
    merged = None
    if output is not None:
        from .rules import results_to_rows

        check_rows = [results_to_rows(c) for c in checks]
        if into is None:
            _stage("ifc")(models, output, checks=check_rows, guid_seed=scan_seed, **cfg["ifc"],
                          deviations=[d.ifc_properties(len(m.flights), len(m.landings))
                                      for d, m in zip(deviations, models)])
        else:
            from .ifc.merge import merge_into

            merged = merge_into(into, models, output, checks=check_rows, guid_seed=scan_seed)
        outputs["ifc"] = str(output)
    if bcf is not None:
        from .export.bcf import export_bcf
        from .ifc.locate import stair_targets

        targets = merged.targets if into is not None else stair_targets(staged_file(output))
        export_bcf(bcf, output, list(zip(targets, checks)))
        outputs["bcf"] = str(bcf)
    if json_path is not None:
        _write_json(json_path, found.stairs, models, checks, found.source, found.fit_checks, deviations)
        outputs["json"] = str(json_path)
    _write_exports(found, outputs, deviation=deviation, xlsx=xlsx, dyn=dyn)
    return merged


def _write_exports(found: _Found, outputs: dict[str, str], *, deviation, xlsx, dyn) -> None:
    """The deviation cloud, the Excel sheet and the Dynamo graph that reads it."""
    if deviation is not None:
        from .deviation import deviation_cloud
        from .io import write

        write(deviation_cloud(found.cloud, found.deviations), deviation)
        outputs["deviation"] = str(deviation)
    if dyn is not None and xlsx is None:
        xlsx = Path(dyn).with_suffix(".xlsx")  # the Dynamo graph reads this sheet
    if xlsx is not None:
        from .export import export_excel

        export_excel(found.models, xlsx, checks=found.checks)
        outputs["xlsx"] = str(xlsx)
    if dyn is not None:
        from .export import export_dynamo

        export_dynamo(dyn, xlsx)
        outputs["dyn"] = str(dyn)


def _write_report(report, found: _Found, shown_timings, timings: dict[str, float], outputs: dict[str, str]) -> None:
    from .report import render_report

    t0 = time.perf_counter()
    render_report(report, cloud=found.cloud, labels=found.labels, stairs=found.stairs, models=found.models,
                  checks=found.checks, timings=shown_timings, title=Path(found.source).name,
                  deviations=found.deviations)
    timings["report"] = time.perf_counter() - t0
    outputs["report"] = str(report)


def _without_labels(cloud: PointCloud) -> PointCloud:
    if "label" not in cloud.attributes:
        return cloud
    return PointCloud(cloud.xyz, {k: v for k, v in cloud.attributes.items() if k != "label"}, cloud.offset, cloud.source)


def _by_geometry(cloud: PointCloud, cfg) -> tuple:
    """Stairs found in the geometry alone; a label field the file carried is not ours and is ignored.

    A cloud the pipeline levelled is not levelled again: without labels the
    extraction would level on the floor's normal alone, which is meant for a
    raw camera frame (the pipeline's own levelling already treats one so).
    """
    opts = dict(cfg["extract"])
    if cfg["pipeline"]["level"]:
        opts["level"] = False
    return tuple(_stage("extract")(_without_labels(cloud), None, **opts))


def _declared_points(scan, read_options) -> int:
    """Points the scan file's header declares (0 when it does not say, or cannot be streamed)."""
    from .io import stream

    try:
        st = stream(scan, **{k: v for k, v in dict(read_options or {}).items() if k != "max_memory_bytes"})
    except Exception:  # the read below reports a bad file with its own message
        return 0
    try:
        return int(st.point_count or 0)
    finally:
        close = getattr(st.chunks, "close", None)
        if close is not None:
            close()


def _tiles_needed(declared: int, tile_above: int, scan, read_options) -> bool:
    """Whether the scan goes the tiled path (over ``tile_above`` points); an untiled run that would not
    fit the memory budget is refused here, with one line, rather than by the kernel's OOM killer."""
    from .io._common import human_bytes, memory_budget
    from .resources import estimate

    if not declared:
        return False
    if tile_above and declared > tile_above:
        return True
    need = estimate(declared)
    budget = memory_budget(dict(read_options or {}).get("max_memory_bytes"))
    if need > budget:
        raise ReadError(
            f"{scan}: its {declared:,} points need about {human_bytes(need)} untiled, over the memory budget of "
            f"{human_bytes(budget)}; set [pipeline] tile_above below {declared:,} to process it in tiles, "
            "or raise --max-memory"
        )
    return False


def _read_level_classify(scan, cfg, pipe, read_options, timings):
    # on a cold kernel cache a second process starts compiling the classifier's last
    # kernels now, while this one reads and levels the scan
    notice_if_cold()
    with timed("read", timings):
        if isinstance(scan, PointCloud):
            cloud = scan
        else:
            cloud = _stage("read")(scan, **{**cfg["read"], **dict(read_options or {})})
    source = cloud.source or str(scan)
    # a label field the file carries (a simulator's truth, another tool's classes) is not
    # ours: levelling and extraction see the classifier's labels, or none
    cloud = _without_labels(cloud)
    with timed("units", timings):
        cloud, scale = convert_units(cloud, pipe["units"])

    from .stairs.level import is_camera_frame

    # (judged in the frame's own axes: once levelled, a frame looking down at a
    # stair is a cone about -z, like a crop of a TLS scan below its scanner)
    frame = pipe["frames_by_geometry"] and is_camera_frame(cloud)
    rotation = None
    if pipe["level"]:
        with timed("level", timings):
            cloud, rotation = _stage("level")(cloud, **cfg["level"])
    if frame:
        log.info("%s: a single depth-camera frame; the stair is searched in the geometry alone", source)
        return cloud, None, rotation, source
    with timed("classify", timings):
        from .classify import load_default_model, load_model

        clf = load_model(pipe["model"]) if pipe["model"] else load_default_model()
        classification = _stage("classify")(cloud, clf, **cfg["classify"])
    return cloud, classification.labels, rotation, source


def _warn_implausible(stairs, source):
    for p in stairs:
        for f in p.flights:
            rh = f.riser_height.value
            if rh > 0.3 or rh < 0.05:
                log.warning(
                    "%s: measured riser height %.3f is implausible in metres; is the scan in another unit? (use --units)",
                    source, rh,
                )
                return


def _agreement_dict(model) -> dict:
    """The worst fitted-versus-measured row of a model, as plain data."""
    from .design.fit import compare_with_measurement

    worst = compare_with_measurement(model).worst
    if worst is None:
        return {"worst": None}
    return {"worst": {"quantity": worst.quantity, "where": worst.where, "fitted": _finite(worst.fitted),
                      "measured": _finite(worst.measured), "difference": _finite(worst.difference),
                      "allowed": worst.allowed, "ratio": _finite(worst.ratio), "unit": worst.unit,
                      "text": worst.text()}}


def _finite(x):
    return None if x is None or not np.isfinite(x) else float(x)


def _write_json(path, stairs, models, checks, source, fit_checks=(), deviations=()):

    from .rules import results_to_json

    def rows(c):
        out = results_to_json(c)
        return json.loads(out) if isinstance(out, str) else out

    doc = {
        "schema_version": SCHEMA_VERSION,
        "source": source,
        "stairs": [to_dict(s) for s in stairs],
        "models": [to_dict(m) for m in models],
        # code checks of the measured stairs; the model checks of the fitted designs apart
        "checks": [rows(c) for c in checks],
        "fit_checks": [rows(c) for c in fit_checks],
        "agreement": [_agreement_dict(m) for m in models],
        "deviations": [d.to_dict() for d in deviations],
    }
    write_text(path, json.dumps(doc, indent=2))


def _value(fitted: float, measured: float, scale: float = 1000.0, digits: int = 1) -> str:
    """The written value, and the measured one beside it where they differ at the shown precision."""
    a, b = f"{scale * fitted:.{digits}f}", f"{scale * measured:.{digits}f}"
    return f"{a} mm" if a == b else f"{a} mm (measured {b})"


def _status_counts(checks) -> str:
    counts: dict[str, int] = {}
    for r in checks:
        status = getattr(r, "status", None) or r.get("status")
        counts[status] = counts.get(status, 0) + 1
    return ", ".join(f"{v} {k}" for k, v in sorted(counts.items())) or "none"


def summary_lines(result: PipelineResult) -> list[str]:
    """The closing summary, one staircase a block, in the field's words.

    The numbers are the ones written (the IFC, the sheet, the JSON models); the
    measured value stands beside one wherever the two differ at the shown precision.
    """
    from .design.fit import compare_with_measurement

    lines = [f"{result.source}: {result.point_count:,} points, {len(result.stairs)} staircase(s)"]
    fit_checks = result.fit_checks or ((),) * len(result.models)
    for i, (m, p, checks, fc) in enumerate(zip(result.models, result.stairs, result.checks, fit_checks), 1):
        lines.append(f"  stair {i}: {m.stair_type} ({m.turn}), template {m.template}, {len(m.flights)} flight(s), "
                     f"{len(m.landings)} landing(s), storeys {m.storey_elevations[0]:+.3f} to {m.storey_elevations[-1]:+.3f} m")
        measured = p.flights if len(p.flights) == len(m.flights) else [None] * len(m.flights)
        for j, (fm, f) in enumerate(zip(m.flights, measured)):
            if f is None:
                lines.append(f"    flight {chr(97 + j)}: {fm.risers} risers x {1000 * fm.riser_height:.1f} mm, "
                             f"going {1000 * fm.going:.1f} mm, width {1000 * fm.width:.0f} mm")
                continue
            risers = f"{fm.risers} risers" + ("" if fm.risers == f.risers else f" (measured {f.risers})")
            lines.append(
                f"    flight {chr(97 + j)}: {risers} x {_value(fm.riser_height, f.riser_height.value)}, "
                f"going {_value(fm.going, f.going.value)}, width {_value(fm.width, f.width.value, digits=0)}"
            )
        worst = compare_with_measurement(m).worst
        if worst is not None and worst.ratio > 0:
            lines.append(f"    fit: worst disagreement {worst.text()}")
        elif worst is not None:
            lines.append("    fit: every written value is the measured one")
        for w in m.warnings:
            lines.append(f"    warning: {w}")
        lines.append("    checks (measured stair): " + _status_counts(checks))
        if fc:
            lines.append("    model checks (fitted design): " + _status_counts(fc))
        dev = result.deviations[i - 1] if i - 1 < len(result.deviations) else None
        if dev is not None and dev.count:
            lines.append(f"    deviation from the scan: RMS {1000 * dev.rms:.1f} mm (robust {1000 * dev.robust_rms:.1f} mm), "
                         f"largest {1000 * dev.largest:+.1f} mm "
                         f"over {dev.count:,} points ({dev.far:,} beyond {1000 * dev.max_distance:.0f} mm)")
    if result.merge is not None:
        lines += result.merge.summary_lines()
    t = ", ".join(f"{k} {v:.1f}s" for k, v in result.timings.items())
    lines.append(f"  time: {t}; peak memory {result.peak_memory_mb:.0f} MB")
    return lines

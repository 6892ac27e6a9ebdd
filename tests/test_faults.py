"""Fuzz and fault suite: what a hostile but fair user does, and what must hold every time.

Every case states the same contract: the exit code, exactly one line on stderr,
no traceback, no temporary file left beside the outputs, and every input byte
unchanged (checksum before and after). Malformed files are made from tiny
clouds and cut or corrupted at points drawn with a fixed seed; output clashes
and unusable locations are refused before any work. Full disks (a file-size
limit, which works without root) and signals need their own process.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from scan2ifc import io
from scan2ifc.cli import main
from scan2ifc.types import PointCloud

REPO = Path(__file__).resolve().parents[1]
SEED = 22


# --------------------------------------------------------------------------- helpers
def tiny_cloud(n: int = 400, seed: int = SEED, scale: float = 1.0) -> PointCloud:
    rng = np.random.default_rng(seed)
    xyz = rng.uniform(0.0, 4.0, (n, 3)) * scale
    return PointCloud(xyz, {
        "intensity": rng.uniform(0, 1, n).astype(np.float32),
        "rgb": rng.integers(0, 255, (n, 3)).astype(np.uint8),
        # walls and floors only: a read that succeeds ends at once with "no staircase" (exit 3), so the
        # fuzz cases cost the reader's time, not an extraction's on noise
        "label": rng.choice(np.array([11, 33], dtype=np.int32), n),
    })


def checksums(*paths) -> dict:
    out = {}
    for p in paths:
        p = Path(p)
        files = [p] if p.is_file() else sorted(q for q in p.rglob("*") if q.is_file()) if p.is_dir() else []
        for f in files:
            out[str(f)] = hashlib.sha256(f.read_bytes()).hexdigest()
    return out


def leftovers(folder) -> list[str]:
    """Temporary files (ours are ``.<name>.<random><ext>``, ifcopenshell's ``….tmp``) under ``folder``."""
    return sorted(str(p) for p in Path(folder).rglob("*") if p.name.startswith(".") or p.name.endswith(".tmp"))


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip() and ": WARNING: " not in ln]
    assert len(lines) == 1, err
    assert "Traceback" not in err, err
    return lines[0]


def refused(capsys, argv, rc, *needles, inputs=(), folder=None):
    """Run ``main(argv)``; assert the contract; return the stderr line."""
    before = checksums(*inputs)
    got = main([str(a) for a in argv])
    line = one_error_line(capsys)
    assert got == rc, (argv, line)
    for needle in needles:
        assert str(needle) in line, (needle, line)
    assert checksums(*inputs) == before, "an input changed"
    if folder is not None:
        assert leftovers(folder) == []
    return line


@pytest.fixture
def scan(tmp_path):
    path = tmp_path / "scan.ply"
    io.write(tiny_cloud(), path)
    return path


# --------------------------------------------------------------------------- no output may be an input
def _clash_cases(d: Path, scan: Path):
    (d / "hard.ply").unlink(missing_ok=True)
    os.link(scan, d / "hard.ply")
    (d / "soft.ply").unlink(missing_ok=True)
    (d / "soft.ply").symlink_to(scan)
    ifc, truth = d / "model.ifc", d / "truth.json"
    return [
        ([scan, "-o", scan], scan),
        (["run", scan, "-o", d / "hard.ply"], "hard.ply"),                # a hard link to the input
        ([scan, "-o", d / "soft.ply"], "soft.ply"),                        # a symbolic link to the input
        ([scan, "-o", d / "x.ifc", "--json", scan], "--json"),
        ([scan, "-o", d / "x.ifc", "--xlsx", scan], "--xlsx"),
        ([scan, "-o", d / "x.ifc", "--report", scan], "--report"),
        ([scan, "-o", d / "x.ifc", "--dyn", scan], "--dyn"),
        ([scan, "-o", d / "e.ifc", "--json", d / "e.ifc"], "same file"),  # two outputs, one file
        ([scan, "-o", d / "e.ifc", "--report", d / "sub" / ".." / "e.ifc"], "same file"),
        ([scan, "-o", d / "s.xlsx", "--dyn", d / "s.dyn"], "same file"),  # the .dyn's implied sheet
        (["extract", scan, "-o", scan], "refusing"),
        (["classify", scan, "-o", d / "soft.ply"], "refusing"),
        (["train", scan, "-o", d / "m.npz", "--report", scan], "refusing"),
        (["train", scan, "-o", d / "m.npz", "--png", d / "m.npz"], "same file"),
        (["check", ifc, "--json", ifc], "refusing"),
        (["evaluate", ifc, "--truth", truth, "--json", truth], "refusing"),
        (["simulate", "-o", d / "t.ply", "--truth", d / "t.ply"], "same file"),
    ]


def test_no_output_may_be_an_input(tmp_path, scan, capsys):
    (tmp_path / "sub").mkdir()
    (tmp_path / "model.ifc").write_text("ISO-10303-21;\nEND-ISO-10303-21;\n")
    (tmp_path / "truth.json").write_text('{"stairs": []}')
    for argv, needle in _clash_cases(tmp_path, scan):
        names = sorted(p.name for p in tmp_path.iterdir())
        refused(capsys, argv, 2, needle, inputs=[tmp_path], folder=tmp_path)
        assert sorted(p.name for p in tmp_path.iterdir()) == names, argv  # nothing written


def test_batch_refuses_to_overwrite_an_input_scan(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    victim = out / "summary.csv"  # a CSV point cloud, and the name of the batch's summary
    io.write(tiny_cloud(50), victim)
    refused(capsys, ["batch", victim, "-o", out], 2, "summary.csv", "refusing", inputs=[victim], folder=out)


# --------------------------------------------------------------------------- every output location first
def _location_cases(d: Path):
    blocker = d / "afile"
    blocker.write_text("x")
    (d / "adir.ifc").mkdir()
    cases = [
        (d / "missing" / "x", "does not exist"),
        (blocker / "x", "not a folder"),    # ENOTDIR: works as root, unlike permission bits
        (d / "adir.ifc", "is a directory"),
    ]
    if Path("/proc/self").is_dir():
        cases.append((Path("/proc/scan2ifc-test.ifc"), "cannot write"))  # a folder that takes no files
    return cases


@pytest.mark.parametrize("option", ["-o", "--json", "--xlsx", "--dyn", "--report"])
def test_run_checks_every_output_location_before_any_work(tmp_path, scan, capsys, option):
    for target, problem in _location_cases(tmp_path):
        argv = [scan, "-o", tmp_path / "out.ifc", option, target] if option != "-o" else [scan, "-o", target]
        t0 = time.perf_counter()
        line = refused(capsys, argv, 2, problem, inputs=[scan], folder=tmp_path)
        assert str(target.parent) in line
        assert time.perf_counter() - t0 < 5, "the location was checked after the work"
        assert not (tmp_path / "out.ifc").exists()  # no output appears when another cannot


@pytest.mark.parametrize("argv_of", [
    lambda s, t: ["extract", s, "-o", t],
    lambda s, t: ["classify", s, "-o", t],
    lambda s, t: ["train", s, "-o", t],
    lambda s, t: ["check", s.with_suffix(".ifc"), "--json", t],
    lambda s, t: ["evaluate", s.with_suffix(".ifc"), "--truth", s.with_suffix(".json"), "--json", t],
    lambda s, t: ["simulate", "-o", t],
    lambda s, t: ["batch", s, "-o", Path(t).parent / "sub"],
])
def test_every_command_checks_its_output_location(tmp_path, scan, capsys, argv_of):
    scan.with_suffix(".ifc").write_text("ISO-10303-21;\nEND-ISO-10303-21;\n")
    scan.with_suffix(".json").write_text('{"stairs": []}')
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    refused(capsys, argv_of(scan, blocker / "out.x"), 2, "afile", inputs=[scan], folder=tmp_path)


# --------------------------------------------------------------------------- readers refuse what is incomplete
def _ifc_bytes(tmp_path) -> bytes:
    from scan2ifc.design.templates import load_template
    from scan2ifc.ifc import write_ifc

    path = tmp_path / "whole.ifc"
    write_ifc([load_template("HALF_TURN_STAIR_LEFT").build()], path)
    return path.read_bytes()


def test_check_refuses_a_truncated_ifc(tmp_path, capsys):
    data = _ifc_bytes(tmp_path)
    rng = np.random.default_rng(SEED)
    cuts = [0.1, 0.5, 0.9, *rng.uniform(0.1, 0.99, 5)]
    for frac in cuts:
        cut = tmp_path / f"cut{int(frac * 100)}.ifc"
        cut.write_bytes(data[: int(len(data) * frac)])
        report = tmp_path / "report.json"
        refused(capsys, ["check", cut, "--json", report], 2, cut.name, "truncated or damaged IFC",
                inputs=[cut], folder=tmp_path)
        assert not report.exists()
    assert main(["check", str(tmp_path / "whole.ifc")]) in (0, 1)  # the whole file is read
    capsys.readouterr()


def test_check_refuses_an_ifc_with_a_missing_entity(tmp_path, capsys):
    lines = _ifc_bytes(tmp_path).split(b"\n")
    ids = [ln.split(b"=")[0] for ln in lines if re.match(rb"#\d+=IFCDIRECTION", ln)]
    damaged = tmp_path / "damaged.ifc"
    damaged.write_bytes(b"\n".join(ln for ln in lines if not ln.startswith(ids[0] + b"=")))
    refused(capsys, ["check", damaged], 2, "truncated or damaged IFC", inputs=[damaged], folder=tmp_path)
    refused(capsys, ["evaluate", damaged, "--truth", damaged], 2, "truncated or damaged IFC", inputs=[damaged])


def test_check_on_a_folder_says_it_is_a_folder(tmp_path, capsys):
    refused(capsys, ["check", tmp_path], 2, "is a directory")


FORMATS = {
    "bin.ply": {}, "ascii.ply": {"format": "ascii"}, "scan.las": {}, "scan.laz": {},
    "bin.pcd": {}, "ascii.pcd": {"encoding": "ascii"}, "zip.pcd": {"encoding": "binary_compressed"},
    "scan.e57": {}, "scan.xyz": {}, "scan.pts": {}, "scan.csv": {},
}
TEXT = (".xyz", ".csv")  # no declared count: a cut at a line end is a smaller, whole file


def _write_format(folder: Path, name: str) -> Path:
    path = folder / name
    io.write(tiny_cloud(300), path, **FORMATS[name])
    return path


@pytest.mark.parametrize("name", sorted(FORMATS))
def test_truncated_point_clouds_are_refused(tmp_path, capsys, name):
    whole = _write_format(tmp_path, name)
    data = whole.read_bytes()
    rng = np.random.default_rng([SEED, len(name)])
    for frac in sorted(rng.uniform(0.02, 0.97, 6)):
        cut = tmp_path / f"cut{name}"
        cut.write_bytes(data[: int(len(data) * frac)])
        out = tmp_path / "params.json"
        before = checksums(cut)
        rc = main(["extract", str(cut), "-o", str(out), "-q"])
        line = one_error_line(capsys)
        assert checksums(cut) == before
        assert leftovers(tmp_path) == []
        if whole.suffix in TEXT:
            assert rc in (2, 3), line  # rows cut at a line end read as a smaller file
        else:
            assert rc == 2 and cut.name in line, (frac, line)
        out.unlink(missing_ok=True)


def _corruptions(name: str, data: bytes) -> list[tuple[str, bytes]]:
    """(what, bytes): a broken magic, a huge declared count, header bytes flipped at seeded points."""
    rng = np.random.default_rng([SEED, 7, len(name)])
    # PCD starts with a comment line: its FIELDS line is what makes it a PCD
    cases = [("magic", data.replace(b"FIELDS", b"FIELDX", 1) if name.endswith(".pcd") else b"\x00\xff" + data[2:])]
    text = data[:2000]
    for pattern in (rb"element vertex \d+", rb"POINTS \d+", rb"WIDTH \d+"):
        m = re.search(pattern, text)
        if m:
            huge = re.sub(rb"\d+", b"900000000000", m.group(0))
            cases.append(("huge count", data[: m.start()] + huge + data[m.end():]))
    if name.endswith((".las", ".laz")):  # the legacy uint32 count at byte 107, LAS 1.4's uint64 at 247
        cases.append(("legacy count, which LAS 1.4 may ignore", data[:107] + (2 ** 32 - 1).to_bytes(4, "little") + data[111:]))
        # a VLR count no file can hold (laspy would loop over it for tens of seconds)
        cases.append(("huge VLR count", data[:100] + (2 ** 31).to_bytes(4, "little") + data[104:]))
        if data[25] >= 4:
            cases.append(("huge count", data[:247] + (10 ** 12).to_bytes(8, "little") + data[255:]))
    if name.endswith(".pts"):
        cases.append(("huge count", b"900000000000\n" + data.split(b"\n", 1)[1]))
    for k in range(3):
        buf = bytearray(data)
        for i in rng.integers(0, min(len(buf), 400), 4):
            buf[i] = int(rng.integers(0, 256))
        cases.append((f"flipped header {k}", bytes(buf)))
    return cases


@pytest.mark.parametrize("name", sorted(FORMATS))
def test_corrupted_point_clouds_fail_in_one_line(tmp_path, capsys, name):
    data = _write_format(tmp_path, name).read_bytes()
    for what, bad in _corruptions(name, data):
        path = tmp_path / f"bad{name}"
        path.write_bytes(bad)
        before = checksums(path)
        rc = main(["extract", str(path), "-o", str(tmp_path / "p.json"), "-q"])
        line = one_error_line(capsys)
        assert rc in (2, 3), (what, line)  # never an internal error; a harmless flip may still read
        if what == "magic" or what.startswith("huge"):
            assert rc == 2 and path.name in line, (what, line)
        assert checksums(path) == before
        assert leftovers(tmp_path) == []


@pytest.mark.parametrize("name", ["bin.ply", "ascii.pcd", "scan.xyz"])
def test_nan_and_inf_coordinates(tmp_path, capsys, name):
    cloud = tiny_cloud(200)
    xyz = cloud.xyz.copy()
    xyz[::3, 0] = np.nan
    xyz[1::3, 2] = np.inf
    xyz[2::3, 1] = -np.inf
    path = tmp_path / name
    # write() refuses non-finite points, so the file is made by another tool: the format's own writer
    io.formats()[path.suffix].load().write(PointCloud(xyz, {}), path, **FORMATS.get(name, {}))
    refused(capsys, ["extract", path, "-o", tmp_path / "p.json", "--unlabelled"], 2, name,
            inputs=[path], folder=tmp_path)


# --------------------------------------------------------------------------- exit codes, --debug
def test_debug_works_before_and_after_the_subcommand(tmp_path, capsys):
    missing = tmp_path / "missing.ply"
    for argv in (["--debug", "info", missing], ["info", missing, "--debug"], ["--debug", missing, "-o", "x.ifc"]):
        assert main([str(a) for a in argv]) == 2
        assert "Traceback" in capsys.readouterr().err
    assert main(["-q", "info", str(missing)]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_an_internal_error_is_exit_4_with_a_pointer_to_debug(tmp_path, monkeypatch, capsys):
    from scan2ifc.commands import info as info_command

    def bug(args):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(info_command, "run", bug)
    line = refused(capsys, ["info", tmp_path / "x.ply"], 4, "internal error", "ZeroDivisionError", "--debug")
    assert "bug" in line


def test_no_staircase_in_feet_hints_at_the_units(tmp_path, capsys):
    path = tmp_path / "feet.ply"
    io.write(tiny_cloud(300, scale=6.0), path)  # 24 units tall: a two-storey stairwell in feet
    line = refused(capsys, ["extract", path, "-o", tmp_path / "p.json"], 3, "no staircase", "--units",
                   inputs=[path])
    assert "ft" in line


# --------------------------------------------------------------------------- bounded resources
def test_classify_in_millimetres_is_read_as_millimetres(tmp_path, capsys):
    path = tmp_path / "mm.ply"
    io.write(tiny_cloud(3000, scale=1500.0), path)  # 6000 units across: a 6 m room in millimetres
    out = tmp_path / "lab.ply"
    assert main(["classify", str(path), "-o", str(out), "-q"]) == 0
    err = capsys.readouterr().err
    assert "reading it as mm" in err
    assert np.ptp(io.read(out).xyz, axis=0).max() < 10.0  # metres


def test_classify_refuses_a_scan_over_the_memory_budget(tmp_path, capsys):
    path = tmp_path / "big.ply"
    io.write(tiny_cloud(20_000), path)
    refused(capsys, ["classify", path, "-o", tmp_path / "lab.ply", "--max-memory", "1M"], 2,
            "20,000 points", "over the memory budget", "--max-memory", inputs=[path], folder=tmp_path)
    assert not (tmp_path / "lab.ply").exists()


def test_run_refuses_an_untiled_scan_over_the_memory_budget(tmp_path, capsys):
    path = tmp_path / "big.ply"
    io.write(tiny_cloud(20_000), path)
    (tmp_path / "p.toml").write_text("[pipeline]\ntile_above = 0\n")
    refused(capsys, [path, "-o", tmp_path / "x.ifc", "--config", tmp_path / "p.toml", "--max-memory", "2M"], 2,
            "20,000 points", "over the memory budget", "tile_above", inputs=[path], folder=tmp_path)


# --------------------------------------------------------------------------- full disks and signals (own process)
def _subprocess(script: str, *args, limit: int | None = None, **popen):
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
           "PYTHONDONTWRITEBYTECODE": "1"}

    def pre():
        for sig in (signal.SIGTERM, signal.SIGHUP):  # as a terminal would start it, even under nohup
            signal.signal(sig, signal.SIG_DFL)
        if limit is not None:
            import resource

            # ignored before the interpreter starts: a write past the limit fails (EFBIG) instead of
            # killing the process while it imports (the CLI ignores SIGXFSZ itself as well)
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(script), *map(str, args)], env=env,
                            preexec_fn=pre, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen)


_MAIN = "import sys; from scan2ifc.cli import main; sys.exit(main(sys.argv[1:]))"


def test_a_full_disk_names_the_path_and_leaves_nothing(tmp_path):
    """RLIMIT_FSIZE: every write past the limit fails with EFBIG, as on a full disk (no root needed)."""
    ifc = tmp_path / "model.ifc"
    ifc.write_bytes(_ifc_bytes(tmp_path))
    (tmp_path / "whole.ifc").unlink()
    old = tmp_path / "report.json"
    old.write_text("the previous report")
    before = checksums(ifc, old)
    p = _subprocess(_MAIN, "check", ifc, "--json", old, limit=600)
    _, err = p.communicate(timeout=120)
    lines = err.strip().splitlines()
    assert p.returncode == 2, err
    assert len(lines) == 1 and "Traceback" not in err
    assert lines[0] == f"scan2ifc: error: {old}: cannot write: File too large"
    assert checksums(ifc, old) == before  # the old report is untouched
    assert leftovers(tmp_path) == []


def test_a_full_disk_under_ifcopenshell_names_the_path(tmp_path):
    """ifcopenshell reports a failed write as 'RuntimeError: An unknown error occurred' and leaves its own
    temporary: the writer must say what and where, and leave nothing."""
    script = """
        import signal, sys, resource
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        from scan2ifc.errors import WriteError
        from scan2ifc.ifc import write_ifc
        from scan2ifc.design.templates import load_template
        model = load_template("HALF_TURN_STAIR_LEFT").build()
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
        try:
            write_ifc([model], sys.argv[1])
        except WriteError as exc:
            print(exc)
    """
    target = tmp_path / "out.ifc"
    p = _subprocess(script, target)
    out, err = p.communicate(timeout=120)
    assert out.strip() == f"{target}: cannot write: File too large", err
    assert not target.exists() and leftovers(tmp_path) == []


_STALL = """
    import sys, time
    import scan2ifc.atomic as atomic
    real = atomic.atomic_path
    from contextlib import contextmanager

    @contextmanager
    def slow(path, suffix=None):
        with real(path, suffix) as tmp:
            yield tmp
            print("WRITING", path, flush=True)
            time.sleep(60)  # the signal arrives here, the temporary half-made

    atomic.atomic_path = slow
    from scan2ifc.cli import main
    sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("signame", ["SIGTERM", "SIGHUP", "SIGINT"])
def test_a_signal_during_the_writes_removes_every_temporary(tmp_path, signame):
    ifc = tmp_path / "model.ifc"
    ifc.write_bytes(_ifc_bytes(tmp_path))
    (tmp_path / "whole.ifc").unlink()
    before = checksums(ifc)
    report = tmp_path / "report.json"
    p = _subprocess(_STALL, "check", ifc, "--json", report)
    line = p.stdout.readline()
    while line and not line.startswith("WRITING"):
        line = p.stdout.readline()
    assert line.startswith("WRITING"), p.stderr.read()
    assert leftovers(tmp_path), "the temporary should exist while writing"
    sig = getattr(signal, signame)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    lines = err.strip().splitlines()
    assert p.returncode == 128 + sig, err
    assert len(lines) == 1 and "Traceback" not in err, err
    assert leftovers(tmp_path) == [] and not report.exists()
    assert checksums(ifc) == before


def test_a_signal_between_staged_outputs_removes_all_of_them(tmp_path):
    """simulate writes its scan, then its truth: a SIGTERM while the truth is written removes both temporaries
    and replaces neither output."""
    scan, truth = tmp_path / "s.ply", tmp_path / "t.json"
    scan.write_text("old scan")
    truth.write_text("old truth")
    before = checksums(scan, truth)
    p = _subprocess(_STALL.replace('time.sleep(60)', 'time.sleep(60 if str(path).endswith(".json") else 0)'),
                    "simulate", "--type", "straight", "--points", "3000", "-o", scan, "--truth", truth)
    line = p.stdout.readline()
    while line and not (line.startswith("WRITING") and line.strip().endswith(".json")):
        line = p.stdout.readline()
    assert line.strip().endswith(".json"), p.stderr.read()
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 128 + signal.SIGTERM, err
    assert len(err.strip().splitlines()) == 1, err
    assert checksums(scan, truth) == before
    assert leftovers(tmp_path) == []


# --------------------------------------------------------------------------- all outputs or none
def test_a_failing_output_replaces_no_other(tmp_path):
    from scan2ifc.atomic import atomic_path, staged, write_text
    from scan2ifc.errors import WriteError

    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    with pytest.raises(WriteError, match="b.txt: cannot write"):
        with staged():
            write_text(a, "new a")
            assert a.read_text() == "old a"  # staged, not renamed yet
            with atomic_path(b):
                raise OSError(28, "No space left on device")
    assert a.read_text() == "old a" and not b.exists()
    assert leftovers(tmp_path) == []
    with staged():
        write_text(a, "new a")
        write_text(b, "new b")
    assert a.read_text() == "new a" and b.read_text() == "new b"
    assert json.dumps(sorted(p.name for p in tmp_path.iterdir())) == '["a.txt", "b.txt"]'


def test_a_folder_without_write_permission_is_refused_before_any_work(tmp_path, scan, capsys, monkeypatch):
    """As root (CI) permission bits do not stop a write, so the probe's own failure is simulated: the
    check must rest on trying to create a file, not on the bits (os.access is wrong for root and ACLs)."""
    import tempfile

    real = tempfile.mkstemp
    ro = tmp_path / "readonly"
    ro.mkdir()

    def mkstemp(*args, dir=None, **kwargs):
        if dir is not None and Path(dir).resolve() == ro.resolve():
            raise PermissionError(13, "Permission denied")
        return real(*args, dir=dir, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    for argv in ([scan, "-o", tmp_path / "x.ifc", "--json", ro / "p.json"],
                 [scan, "-o", tmp_path / "x.ifc", "--report", ro / "r.html"],
                 ["extract", scan, "-o", ro / "p.json"]):
        line = refused(capsys, argv, 2, inputs=[scan], folder=tmp_path)
        assert line.endswith(": cannot write: Permission denied") and str(ro) in line
        assert not (tmp_path / "x.ifc").exists()


def test_truncated_json_inputs_are_refused(tmp_path, capsys):
    from scan2ifc.design.templates import load_template
    from scan2ifc.types import to_dict

    doc = json.dumps({"stairs": [to_dict(load_template("HALF_TURN_STAIR_LEFT").build())]})
    whole = tmp_path / "p.json"
    whole.write_text(doc)
    rng = np.random.default_rng(SEED)
    for frac in rng.uniform(0.05, 0.95, 4):
        cut = tmp_path / "cut.json"
        cut.write_text(doc[: int(len(doc) * frac)])
        for argv in (["check", cut], ["evaluate", cut, "--truth", whole], ["evaluate", whole, "--truth", cut]):
            refused(capsys, argv, 2, "cut.json", inputs=[cut, whole], folder=tmp_path)


def test_a_hangup_ignored_by_whoever_started_us_stays_ignored(monkeypatch):
    """Under nohup SIGHUP is ignored on purpose: the CLI must not turn it back into an ending."""
    from scan2ifc import cli

    monkeypatch.setattr(signal, "getsignal", lambda sig: signal.SIG_IGN if sig == signal.SIGHUP else None)
    installed = {}
    monkeypatch.setattr(signal, "signal", lambda sig, handler: installed.setdefault(sig, handler))
    cli._install_signals()
    assert signal.SIGHUP not in installed and installed[signal.SIGTERM] is cli._raise_terminated


@pytest.mark.parametrize("shape", ["one point repeated", "three points", "1e15 across", "a plane", "a line",
                                   "a micrometre across"])
def test_odd_but_valid_clouds_end_in_one_line_naming_the_file(tmp_path, capsys, shape):
    rng = np.random.default_rng(SEED)
    xyz = {
        "one point repeated": np.ones((1000, 3)),
        "three points": rng.uniform(0, 1, (3, 3)),
        "1e15 across": rng.uniform(0, 1, (2000, 3)) * 1e15,
        "a plane": np.c_[rng.uniform(0, 5, (5000, 2)), np.zeros(5000)],
        "a line": np.c_[np.linspace(0, 5, 3000), np.zeros((3000, 2))],
        "a micrometre across": rng.uniform(0, 1e-6, (2000, 3)),
    }[shape]
    path = tmp_path / "odd.ply"
    io.write(PointCloud(xyz, {"intensity": np.full(len(xyz), np.nan, np.float32)}), path)
    for argv in ([path, "-o", tmp_path / "o.ifc"], ["extract", path, "-o", tmp_path / "o.json", "--unlabelled"]):
        before = checksums(path)
        rc = main([str(a) for a in argv])
        line = one_error_line(capsys)  # numpy / scipy warnings on degenerate data are not shown
        assert rc in (2, 3) and "odd.ply" in line, line
        assert checksums(path) == before and leftovers(tmp_path) == []
        assert not (tmp_path / "o.ifc").exists()


def test_staging_belongs_to_one_thread(tmp_path):
    """Two pipelines in one process (a threaded worker): one's staging block must not hold the other's files."""
    import threading

    from scan2ifc.atomic import staged, write_text

    inside, release = threading.Event(), threading.Event()

    def other():
        with staged():
            inside.set()
            release.wait(10)

    t = threading.Thread(target=other)
    t.start()
    inside.wait(10)
    write_text(tmp_path / "mine.txt", "now")  # not staged: this thread has no block open
    assert (tmp_path / "mine.txt").read_text() == "now"
    release.set()
    t.join(10)

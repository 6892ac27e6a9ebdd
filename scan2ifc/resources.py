"""Memory estimates before the heavy stages: refuse with one line, not the kernel's OOM killer.

The figure is per scan point of an untiled run (read, level, features on the
voxel representatives, classify): the end-to-end benchmark peaks at 3.5 GB for
20 M points (README), 175 bytes a point; 180 is used. The budget is the
``--max-memory`` setting, else 60 % of the available memory
(``/proc/meminfo`` MemAvailable).
"""

from __future__ import annotations

from .errors import ReadError

#: memory of an untiled run (or of ``classify``) per scan point, in bytes
BYTES_PER_POINT = 180


def declared_points(scan, read_options=None) -> int:
    """Points the scan file's header declares, read without loading it (0 when it does not say)."""
    from .io import stream

    opts = {k: v for k, v in dict(read_options or {}).items() if k not in ("max_memory_bytes", "units")}
    try:
        st = stream(scan, **opts)
    except Exception:  # the read itself reports a bad file with its own message
        return 0
    try:
        return int(st.point_count or 0)
    except (TypeError, ValueError):
        return 0
    finally:
        close = getattr(st.chunks, "close", None)
        if close is not None:
            close()


def estimate(n_points: int) -> float:
    """Bytes an untiled run over ``n_points`` needs at its peak (about)."""
    return float(n_points) * BYTES_PER_POINT


def check_classify_memory(scan, read_options=None, *, voxel_size=None) -> None:
    """Refuse to classify a scan whose untiled run would not fit the memory budget.

    Raises
    ------
    ReadError
        (exit 2) one line: the point count, the estimate, the budget and the settings that lower it.
    """
    from .io._common import human_bytes, memory_budget

    n = declared_points(scan, read_options)
    need = estimate(n)
    budget = memory_budget(dict(read_options or {}).get("max_memory_bytes"))
    if n and need > budget:
        raise ReadError(
            f"{scan}: classifying its {n:,} points needs about {human_bytes(need)}, over the memory budget of "
            f"{human_bytes(budget)}; subsample it (a coarser --voxel lowers only the features' share), raise "
            "--max-memory, or run the main command (scan2ifc SCAN -o OUT.ifc), which classifies large scans in tiles"
        )

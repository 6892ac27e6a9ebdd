"""Where numba keeps the compiled kernels, and the notice while it compiles them.

Numba's default cache sits in ``__pycache__`` beside the sources. For an
installed package that is inside ``site-packages``: a folder the user may not
write, and files pip does not know about, so ``pip uninstall`` (or an
editable install over a plain one) leaves ``site-packages/scan2ifc/`` behind as
an empty namespace package that shadows the real one. The cache therefore goes
to a per-user folder instead:

1. ``$SCAN2IFC_CACHE_DIR`` when set;
2. else ``$NUMBA_CACHE_DIR`` when the user set it for numba in general;
3. else ``$XDG_CACHE_HOME/scan2ifc/numba`` (``~/.cache/scan2ifc/numba``);
4. a folder under the system's temp directory when none of those is writable.

:func:`configure` runs when :mod:`scan2ifc` is imported, before any module of
ours imports numba; if numba was imported earlier (a notebook), its live
configuration is set as well, which it reads when each kernel is decorated.
"""

from __future__ import annotations

import glob
import logging
import os
import subprocess
import sys
import tempfile

ENV = "SCAN2IFC_CACHE_DIR"

log = logging.getLogger(__name__)

# the first kernel a classification compiles; its cache index tells a warm cache from a cold one
_PROBE_MODULE = "features/_kernels.py"
_PROBE_KERNEL = "_kernels._radius_range-*.nbi"

_notified = False


def default_cache_dir() -> str:
    """The per-user cache folder, before any fallback."""
    if os.environ.get(ENV):
        return os.environ[ENV]
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "scan2ifc", "numba")


def _writable(path: str) -> bool:
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return False
    return os.access(path, os.W_OK | os.X_OK)


def configure() -> str:
    """Point numba's cache at the per-user folder; return that folder."""
    path = default_cache_dir()
    if not _writable(path):
        uid = os.getuid() if hasattr(os, "getuid") else "user"
        path = os.path.join(tempfile.gettempdir(), f"scan2ifc-{uid}", "numba")
        _writable(path)
    os.environ["NUMBA_CACHE_DIR"] = path  # inherited by worker processes (batch, tiling)
    config = sys.modules.get("numba.core.config")
    if config is not None:
        config.CACHE_DIR = path
    return path


def cache_is_warm() -> bool:
    """Whether the feature kernels of this installation are already compiled in the cache."""
    path = os.environ.get("NUMBA_CACHE_DIR") or default_cache_dir()
    source = os.path.join(os.path.dirname(os.path.abspath(__file__)), _PROBE_MODULE)
    try:
        from numba.core.caching import _CacheLocator

        sub = _CacheLocator.get_suitable_cache_subpath(source)
    except Exception:  # a numba without this helper: look anywhere in the cache
        sub = "*"
    return bool(glob.glob(os.path.join(path, sub, _PROBE_KERNEL)))


def notice_if_cold(warm_ahead: bool = True) -> None:
    """Say once, before the first compilation, that the kernels are being compiled.

    With ``warm_ahead`` (and more than one core), a second process compiles the
    classifier's last kernels meanwhile (:mod:`scan2ifc.classify.warm`).
    """
    global _notified
    if _notified:
        return
    _notified = True
    if cache_is_warm():
        return
    log.warning(
        "first run: compiling the point-feature and classifier kernels (once, about 20 s; "
        "cached in %s)", os.environ.get("NUMBA_CACHE_DIR") or default_cache_dir(),
    )
    if warm_ahead and (os.cpu_count() or 1) > 1 and not os.environ.get("SCAN2IFC_NO_WARM_AHEAD"):
        try:
            subprocess.Popen([sys.executable, "-m", "scan2ifc.classify.warm"], stdin=subprocess.DEVNULL,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        except OSError:  # no second process: this one compiles everything, as it would anyway
            pass


def threads() -> int:
    """How many threads the compiled kernels may use: numba's setting (``NUMBA_NUM_THREADS``)."""
    from numba.core import config

    return max(1, int(config.NUMBA_NUM_THREADS))


_pool = None
_pool_key = (0, 0)


def parallel_range(kernel, items: int, *, chunks_per_thread: int = 8, **args) -> None:
    """Run ``kernel(lo, hi, **args)`` over the items ``[0, items)`` in chunks on a pool of threads.

    The kernels are serial and release the GIL (``nogil=True``); threads take
    the place of numba's ``parallel=True``, whose loop transformation tripled
    each kernel's compile time (3 to 4 s more apiece on a first run). Every
    item is computed by the same code whatever the chunk, so the results are
    the same bits on any number of threads.
    """
    global _pool, _pool_key
    n = items
    kernel(0, 0, **args)  # compiled (or loaded) once, here, before threads share it
    nt = min(threads(), n)
    if nt <= 1:
        kernel(0, n, **args)
        return
    if _pool is None or _pool_key[0] != os.getpid() or _pool_key[1] < nt:  # a forked worker starts its own
        from concurrent.futures import ThreadPoolExecutor

        _pool = ThreadPoolExecutor(nt, thread_name_prefix="scan2ifc-kernel")
        _pool_key = (os.getpid(), nt)
    edges = [n * i // (nt * chunks_per_thread) for i in range(nt * chunks_per_thread + 1)]
    jobs = [_pool.submit(kernel, a, b, **args) for a, b in zip(edges[:-1], edges[1:]) if b > a]
    for job in jobs:
        job.result()

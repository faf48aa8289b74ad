"""numba's start-up in every process of the fleet, made before the first kernel loads.

Every process of a fleet loads (or compiles) its numba kernels before tick 0, and two of numba's own
start-up costs are work no kernel of the project needs: its BLAS probe, which imports all of
scipy.linalg (:func:`_load_numba_arrays`), and the rebuild of its whole compiler context before a
kernel is loaded from the cache (:func:`_lean_cache_loads`). Importing this module skips both, once per
process. :mod:`fleet.cells` imports it first, and every process imports that (through :mod:`fleet.grid`)
before its first kernel loads.
"""

from __future__ import annotations

import importlib.abc
import sys
from typing import Any


class _RefuseScipyLinalg(importlib.abc.MetaPathFinder):
    """An import hook that fails ``scipy.linalg`` (and below), for :func:`_load_numba_arrays` alone."""

    def find_spec(self, fullname: str, path: object = None, target: object = None) -> None:
        if fullname == "scipy.linalg" or fullname.startswith("scipy.linalg."):
            raise ImportError(f"{fullname}: not while numba probes for BLAS (fleet.numba_setup)")
        return None


def _load_numba_arrays() -> None:
    """Load numba's array library without its BLAS probe, once per process.

    The first time numba compiles or loads a kernel it imports ``numba.np.arraymath``, whose import
    probes for BLAS by importing ``scipy.linalg.cython_blas``: all of scipy.linalg, about 0.23 s of CPU,
    in every process of a fleet before tick 0. No kernel of the project calls BLAS (``np.dot`` or
    ``np.linalg`` inside a kernel), so here the probe fails and numba notes that there is no BLAS; a
    kernel that did call it would fail to compile with numba's message naming scipy. scipy.linalg still
    imports as usual afterwards, and a process that imported it earlier keeps numba's BLAS.
    """
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return
    refuse = _RefuseScipyLinalg()
    sys.meta_path.insert(0, refuse)
    try:
        import numba.np.arraymath  # noqa: F401  (its import is the probe)
    finally:
        sys.meta_path.remove(refuse)


def _lean_cache_loads() -> None:
    """Load a cached kernel without rebuilding numba's compiler first, once per process.

    Before it loads a kernel from its cache, numba refreshes its whole compiler context: it imports
    and installs every typing and lowering registry it has (about 0.1 s of CPU, in every process of a
    fleet before tick 0). Loading needs none of it, only numba's runtime (``rtsys``), which allocates
    the kernels' arrays; a kernel that is not in the cache is compiled by numba's compiler, which
    refreshes the context itself. So here a cache load starts the runtime and loads. The replacement
    is made only where ``Cache.load_overload`` is the method it replaces (it calls the same three names
    as numba 0.68's); a numba whose method differs is left as it is.
    """
    from numba.core import caching
    from numba.core.runtime import nrt

    cache = caching.Cache
    if cache.load_overload.__code__.co_names != (
        "refresh",
        "_guard_against_spurious_io_errors",
        "_load_overload",
    ):
        return

    def load_overload(self: Any, sig: Any, target_context: Any) -> Any:
        nrt.rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)
        return None  # the guard swallowed an I/O error: numba compiles instead

    cache.load_overload = load_overload  # type: ignore[method-assign]


_load_numba_arrays()
_lean_cache_loads()

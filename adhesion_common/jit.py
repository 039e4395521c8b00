"""Numba set-up shared by every compiled module of the project (discrete and FEM).

Importing this module first points numba's on-disk cache somewhere writable (see
:func:`ensure_cache_dir`), so every module that compiles with ``cache=True`` takes
``njit`` from here rather than from numba directly.

The discrete kernels use ``@njit(cache=True, fastmath=False, error_model="numpy")``:
strict IEEE arithmetic, so the compiled numbers equal the numpy reference to round-off.

Note on the cache: numba invalidates a cached function when *its own* source file
changes, not when a compiled function it calls from another module changes. After
editing e.g. :mod:`discrete.kernels`, delete ``discrete/__pycache__/*.nbi`` and ``*.nbc``
(or touch the calling modules) before timing or testing the compiled minimizers.
"""
from __future__ import annotations

import os
import sys
import tempfile


def ensure_cache_dir() -> None:
    """Point numba's cache somewhere writable before numba is imported.

    numba caches next to the source (``discrete/__pycache__``) and falls back to a
    user-wide directory; on a read-only install without a usable HOME both can fail
    and every process would recompile (~10 s). We only set ``NUMBA_CACHE_DIR`` when
    the user has not and the install is not writable (the packages of the project are
    installed side by side, so this package's directory stands for all of them).
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    here = os.path.dirname(os.path.abspath(__file__))
    if os.access(here, os.W_OK):
        return
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    for cand in (os.path.join(base, "shell-adhesion", "numba"),
                 os.path.join(tempfile.gettempdir(), f"shell-adhesion-numba-{os.getuid()}")):
        try:
            os.makedirs(cand, exist_ok=True)
        except OSError:
            continue
        if os.access(cand, os.W_OK):
            os.environ["NUMBA_CACHE_DIR"] = cand
            if "numba" in sys.modules:  # already imported: tell its config too
                import numba.core.config as _cfg

                _cfg.CACHE_DIR = cand
            return


ensure_cache_dir()

from numba import njit  # noqa: E402

__all__ = ["ensure_cache_dir", "njit"]

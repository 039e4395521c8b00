"""Start-up cost of a fresh process (what every CLI call pays).

scipy >= 1.15 clones the whole numpy namespace when ``scipy.sparse`` is first imported
(``scipy._lib.array_api_compat.numpy``: ``from numpy import *``), and ``numpy.__all__``
names submodules that numpy otherwise loads only on first use. Four of them are pure
Python, unused by a run of this project, and expensive to import: ``numpy.f2py`` (the
Fortran wrapper generator), ``numpy.testing`` (which imports unittest and
importlib.metadata), ``numpy.ma`` and ``numpy.polynomial``; together about 40 % of the
import time of ``scipy.sparse.linalg`` on this machine. :func:`defer_numpy_submodules`
installs each as a module that is loaded on its first attribute access
(:class:`importlib.util.LazyLoader`), so code that does use them gets the real module, and
everything else skips them.
"""
from __future__ import annotations

import importlib.util
import sys

#: the numpy submodules that scipy's namespace clone would import and a run does not use
DEFERRED_NUMPY_SUBMODULES = ("f2py", "testing", "ma", "polynomial")


def defer_numpy_submodules(names: tuple[str, ...] = DEFERRED_NUMPY_SUBMODULES) -> None:
    """Make ``numpy.<name>`` load on first use instead of when scipy clones numpy's namespace.

    Does nothing once scipy is imported; skips a submodule that is already imported or
    cannot be found.
    """
    if "scipy" in sys.modules:
        return
    import numpy

    for name in names:
        full = f"numpy.{name}"
        if full in sys.modules:
            continue
        try:
            spec = importlib.util.find_spec(full)
        except (ImportError, ValueError):
            continue
        if spec is None or spec.loader is None:
            continue
        loader = importlib.util.LazyLoader(spec.loader)
        spec.loader = loader
        module = importlib.util.module_from_spec(spec)
        sys.modules[full] = module
        loader.exec_module(module)
        # as an attribute too, or numpy's module __getattr__ would import it again
        setattr(numpy, name, module)

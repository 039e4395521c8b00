"""Start-up cost of a fresh process (what every CLI call pays).

scipy >= 1.15 clones the whole numpy namespace when ``scipy.sparse`` is first imported
(``scipy._lib.array_api_compat.numpy``), and ``numpy.__all__`` names ``f2py``, whose lazy
attribute then imports the Fortran wrapper generator: about a third of the import time of
``scipy.sparse.linalg`` on this machine, for a module this project never uses.
:func:`defer_numpy_f2py` installs ``numpy.f2py`` as a module that is loaded on its first
attribute access (:class:`importlib.util.LazyLoader`), so code that does use f2py gets
the real module, and everything else skips it.
"""
from __future__ import annotations

import importlib.util
import sys


def defer_numpy_f2py() -> None:
    """Make ``numpy.f2py`` load on first use instead of when scipy clones numpy's namespace.

    Does nothing if f2py or scipy is already imported, or if the module cannot be found.
    """
    if "numpy.f2py" in sys.modules or "scipy" in sys.modules:
        return
    import numpy

    try:
        spec = importlib.util.find_spec("numpy.f2py")
    except (ImportError, ValueError):
        return
    if spec is None or spec.loader is None:
        return
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules["numpy.f2py"] = module
    loader.exec_module(module)
    # as an attribute too, or numpy's module __getattr__ would import it again
    numpy.f2py = module

"""Discrete-to-continuum mapping (SPEC 2.2): the one implementation lives in
:mod:`adhesion_common.mapping` so that the FEM and the studies share it."""
from adhesion_common.mapping import (  # noqa: F401
    MAPPING_NAME,
    POISSON_RATIO,
    ContinuumConstants,
    discrete_to_continuum,
    effective_thickness,
)

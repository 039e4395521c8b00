"""The geodesic shells of docs/model.md (mesh), as a number both models need: the reference radius
R(N, L0) (the valid bead numbers N = 10 * 3**k + 2 are checked by
:func:`adhesion_common.spec.check_bead_number`).

The discrete model builds the mesh (:mod:`discrete.mesh`); the FEM needs only its radius,
so that it models the same sphere without importing the discrete package. The radius of
the sphere whose geodesic mesh has mean bond length L0 is ``R = L0 / b_k``, with ``b_k`` the
mean bond length of the level-k mesh on the unit sphere (:data:`UNIT_MEAN_BOND`, tabulated
from the mesh itself; tests/test_mesh.py rebuilds the meshes and checks the table).
"""
from __future__ import annotations

from .errors import check_positive_finite
from .spec import level_of_bead_number

#: default mean bond length (sigma), as in all reference work
DEFAULT_L0 = 0.1
#: mean bond length of the level-k geodesic mesh of the unit sphere, k = 1..9 (spec.MAX_LEVEL)
UNIT_MEAN_BOND = {
    1: 0.6651159399627183,
    2: 0.3958541503059128,
    3: 0.23079841019083566,
    4: 0.13366617574173328,
    5: 0.07724836155312435,
    6: 0.0446130279111183,
    7: 0.025759807527352983,
    8: 0.014872850210999307,
    9: 0.008586918617306915,
}


def geodesic_radius(N: int, L0: float = DEFAULT_L0) -> float:
    """Radius (sigma) of the geodesic sphere with ``N`` beads whose mean bond length is ``L0`` (sigma)."""
    k = level_of_bead_number(N)
    L0 = check_positive_finite("L0", L0)
    return float(L0 / UNIT_MEAN_BOND[k])

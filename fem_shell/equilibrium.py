"""One equilibrium of the shell FEM: the state, its observables, stability and convergence.

* :func:`solve_equilibrium` Newton from the sphere (or from given unknowns);
* :func:`observe` the observables of docs/observables.md and the energies of a state;
* :func:`make_equilibrium` wraps a converged Newton result with its observables, Morse
  index and lowest tangent eigenvalues.

Every equilibrium carries its residual norm, tolerance, ``converged`` flag and the
Newton stopping reason; non-convergence raises ConvergenceError.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adhesion_common.errors import ConvergenceError
from adhesion_common.mapping import effective_thickness
from adhesion_common.potential import Z_MIN
from adhesion_common.regime import branch_of, classify

from .banded import lowest_eigenvalues
from .energy import Coefficients
from .newton import newton
from .observables import energies, indentation, meridian_self_intersects, shape
from .problem import ShellProblem
from .shell_setup import ShellSetup


@dataclass
class Equilibrium:
    """A converged state with its observables.

    Attributes
    ----------
    u : ndarray
        Unknowns (see fem_shell.meridian).
    setup : ShellSetup
    observables : dict
        H1, H2, H, d, r, w, z_c (sigma) and the energies E_s, E_b, W, E_tot (eps).
    morse_index : int
    lowest_eigenvalues : ndarray
    residual_norm, tolerance : float
    converged : bool
    reason : str
        Newton's stopping reason, with numbers.
    iterations : int
    stop_reason : str
        One of :data:`adhesion_common.record.STOP_REASONS`.
    """

    u: np.ndarray
    setup: ShellSetup
    observables: dict
    morse_index: int
    lowest_eigenvalues: np.ndarray
    residual_norm: float
    tolerance: float
    converged: bool
    reason: str
    iterations: int = 0
    stop_reason: str = "residual_tol"


def sphere_start(setup: ShellSetup) -> np.ndarray:
    """Undeformed sphere with its bottom pole at the potential minimum 2^(2/9) sigma."""
    return setup.meridian().reference_state(Z_MIN)


def observe(setup: ShellSetup, u: np.ndarray, coefficients: Coefficients, Cs: float | None = None,
            Cb: float | None = None) -> dict:
    """Observables of docs/observables.md, the energies and the regime of the state ``u``.

    ``Cs``, ``Cb`` (default: the setup's) are the constants of the state, for the
    effective thickness used by the regime classifier.
    """
    model = setup.model()
    m = setup.meridian()
    obs = indentation(m, u, L0=setup.L0, kappa=coefficients.kappa, bending=setup.bending)
    obs.update(shape(m, u))
    obs.update(energies(model.assemble(u, coefficients, order=0)))
    obs["self_intersecting"] = meridian_self_intersects(m, u)
    obs["min_height"] = model.min_height(u)
    h = effective_thickness(setup.Cs if Cs is None else Cs, setup.Cb if Cb is None else Cb, setup.L0)
    # axisymmetric: no second inversion measured and no angular modes (rise 0, no polygon)
    regime, order = classify(H1=obs["H1"], H2=obs["H2"], R=setup.R, h=h, tolerance=obs["contact_tol"],
                             bottom_curvature=obs["bottom_curvature"])
    obs.update(regime=regime, polygon_order=order, branch=branch_of(regime), h=h)
    return obs


def solve_equilibrium(setup: ShellSetup, u0: np.ndarray | None = None, rtol: float = 1e-10) -> Equilibrium:
    """Newton equilibrium of ``setup`` from ``u0`` (default: the sphere at the wall minimum).

    Raises
    ------
    ConvergenceError
        If Newton does not converge.
    """
    P = setup.problem("Cb", log=False)
    u0 = sphere_start(setup) if u0 is None else u0
    r = newton(P, u0, setup.Cb, rtol=rtol)
    eq = make_equilibrium(setup, P, r.u, setup.Cb, r)
    check_attached(eq)
    return eq


def check_attached(eq: Equilibrium) -> None:
    """Raise ConvergenceError if ``eq`` is not attached to the wall.

    A shell that drifted far from the wall is a spurious 'equilibrium' (forces ~ z^-4)."""
    if eq.observables["z_c"] > 5.0 * Z_MIN:
        raise ConvergenceError(f"the shell detached from the substrate (lowest point at z = "
                               f"{eq.observables['z_c']:.3g} sigma); no adhering equilibrium reached")


def make_equilibrium(setup: ShellSetup, P: ShellProblem, u: np.ndarray, lam: float, r) -> Equilibrium:
    """The :class:`Equilibrium` at unknowns ``u`` and parameter ``lam`` of ``P``, with the
    convergence record of the Newton result ``r``."""
    g, J = P.residual_jacobian(u, lam)
    return Equilibrium(u=u, setup=setup, observables=observe(setup, u, P.coefficients(lam)),
                       morse_index=P.morse(J), lowest_eigenvalues=lowest_eigenvalues(J, 3),
                       residual_norm=r.residual_norm, tolerance=r.tolerance, converged=r.converged,
                       reason=r.reason, iterations=r.iterations,
                       stop_reason=getattr(r, "stop_reason", "residual_tol"))

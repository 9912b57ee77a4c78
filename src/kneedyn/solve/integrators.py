"""The time integrators a run can take, and the one check of an integrator and its rho_inf.

Two places take them: a run's :class:`~kneedyn.simulate.SolverSettings` (``integrator``,
``rho_inf``) and a model file's ``[solver]`` section (the model's recommendation,
:class:`~kneedyn.model.knee.KneeModel`'s ``recommended_integrator``/``recommended_rho_inf``);
both check them with :func:`check_integrator`, so the rules and their sentences are written once.
"""

from __future__ import annotations

import math

from ..errors import InputError

NEWMARK = "newmark"  #: the paper's integrator (average acceleration, beta = 1/4, gamma = 1/2)
GENERALIZED_ALPHA = "generalized-alpha"  #: the numerically damped one (Arnold & Bruls 2007)
INTEGRATORS = (NEWMARK, GENERALIZED_ALPHA)
DEFAULT_RHO_INF = 0.9  #: generalized-alpha's spectral radius at infinite frequency when none is given (Exudyn's default)


def check_integrator(integrator: str | None, rho_inf: float | None, *, prefix: str = "",
                     recommendation: bool = False) -> float | None:
    """Refuse an integrator that is none of :data:`INTEGRATORS`, a ``rho_inf`` given without
    generalized-alpha, and a ``rho_inf`` that is not a number in [0, 1]; the InputError names
    ``prefix + "integrator"`` or ``prefix + "rho_inf"``. A run's settings must name their
    integrator, and generalized-alpha without a ``rho_inf`` takes :data:`DEFAULT_RHO_INF`; a
    model's ``recommendation`` may name none (None: the paper's rule) and keeps a missing
    ``rho_inf`` missing. Returns ``rho_inf`` as a float, or None."""
    if (integrator is None and not recommendation) or (integrator is not None and integrator not in INTEGRATORS):
        raise InputError(prefix + "integrator", f"the integrator must be one of {', '.join(map(repr, INTEGRATORS))}, "
                         f"got {integrator!r}.")
    if integrator != GENERALIZED_ALPHA:
        if rho_inf is not None:
            raise InputError(prefix + "rho_inf", f"rho_inf applies to the generalized-alpha integrator only: give "
                             f"integrator = \"{GENERALIZED_ALPHA}\", or leave rho_inf out.")
        return None
    if rho_inf is None:
        return None if recommendation else DEFAULT_RHO_INF
    if isinstance(rho_inf, bool) or not (isinstance(rho_inf, (int, float)) and math.isfinite(rho_inf)
                                         and 0.0 <= rho_inf <= 1.0):
        raise InputError(prefix + "rho_inf", f"the spectral radius at infinite frequency must be a number with "
                         f"0 <= rho_inf <= 1 (1: no damping), got {rho_inf!r}.")
    return float(rho_inf)

"""Ligament laws: tension-only springs acting between a tibial and a femoral attachment.

The paper's law (eq. 12): F = K (L - l0)**2 for L > l0, F = 0 otherwise, with l0 the length at
the starting configuration (zero initial strain). A ligament may carry a ``prestrain`` e0, in
which case l0 = L_start / (1 + e0).

Laws are selected by :class:`LigamentLaw`; their parameters travel to the compiled kernel as a
row of a float array so that new laws add a branch here and nowhere else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from .._jit import jit

from ..errors import InputError


class LigamentLaw(IntEnum):
    """Force-elongation law of a ligament."""

    QUADRATIC = 0  #: F = K (L - l0)^2, L > l0 (Moeinzadeh et al. 1983, eq. 12)


N_LAW_PARAMS = 4


@jit
def law_force(law, par, length, l0):
    """Tension F [N] and dF/dL [N/m] of one ligament of current length ``length`` [m]."""
    stretch = length - l0
    if stretch <= 0.0:
        return 0.0, 0.0
    if law == 0:
        k = par[0]
        return k * stretch * stretch, 2.0 * k * stretch
    return np.nan, np.nan


@jit
def law_energy(law, par, length, l0):
    """Strain energy [J] stored at length ``length`` [m]: the integral of F dL from l0."""
    stretch = length - l0
    if stretch <= 0.0:
        return 0.0
    if law == 0:
        return par[0] * stretch * stretch * stretch / 3.0
    return np.nan


@jit
def attachment_geometry(tib, fem, x0, y0, ca, sa):
    """Tibial lever arm rho = T(a) p' [m], ligament vector d = femur - tibia point [m], length L.

    ``ca``, ``sa`` are cos and sin of the tibial rotation alpha.
    """
    rx = ca * tib[0] - sa * tib[1]
    ry = sa * tib[0] + ca * tib[1]
    dx = fem[0] - x0 - rx
    dy = fem[1] - y0 - ry
    return rx, ry, dx, dy, math.sqrt(dx * dx + dy * dy)


@dataclass(frozen=True)
class Ligament:
    """One ligament.

    Parameters
    ----------
    name : short name (``MC``, ``LC``, ``AC``, ``PC`` or any other); columns are ``F_<name>``.
    stiffness : K [N/m^2] of the quadratic law (15 N/mm^2 = 15e6 N/m^2).
    tibia : (x', y') [m] attachment in the tibia frame.
    femur : (x, y) [m] attachment in the femur frame.
    prestrain : e0 [-], strain at the starting configuration (the paper: 0).
    law : the force-elongation law.
    """

    name: str
    stiffness: float
    tibia: tuple[float, float]
    femur: tuple[float, float]
    prestrain: float = 0.0
    law: LigamentLaw = LigamentLaw.QUADRATIC

    def __post_init__(self) -> None:
        object.__setattr__(self, "tibia", (float(self.tibia[0]), float(self.tibia[1])))
        object.__setattr__(self, "femur", (float(self.femur[0]), float(self.femur[1])))
        object.__setattr__(self, "stiffness", float(self.stiffness))
        object.__setattr__(self, "prestrain", float(self.prestrain))
        object.__setattr__(self, "law", LigamentLaw(self.law))
        field = f"ligaments.{self.name}"
        if not self.name or not self.name.replace("_", "").isalnum():
            raise InputError("ligaments", f"ligament name {self.name!r} must be letters, digits or '_'.")
        if self.name == "ext":  # F_ext is the external force column
            raise InputError("ligaments.ext", "the name 'ext' is reserved for the external load columns; rename the ligament.")
        if not (math.isfinite(self.stiffness) and self.stiffness > 0.0):
            raise InputError(f"{field}.stiffness", f"stiffness must be a positive number of N/m^2, got {self.stiffness}.")
        if not all(math.isfinite(v) for v in (*self.tibia, *self.femur)):
            raise InputError(f"{field}", "attachment coordinates must be finite numbers of metres.")
        if not (math.isfinite(self.prestrain) and self.prestrain > -1.0):
            raise InputError(f"{field}.prestrain", f"prestrain must be a number > -1, got {self.prestrain}.")

    def law_parameters(self) -> np.ndarray:
        par = np.zeros(N_LAW_PARAMS)
        par[0] = self.stiffness
        return par

    def force(self, length: float, l0: float) -> float:
        """Tension [N] at ``length`` [m] for slack length ``l0`` [m]."""
        return law_force(int(self.law), self.law_parameters(), float(length), float(l0))[0]

    def energy(self, length: float, l0: float) -> float:
        """Strain energy [J] at ``length`` [m] for slack length ``l0`` [m]."""
        return law_energy(int(self.law), self.law_parameters(), float(length), float(l0))

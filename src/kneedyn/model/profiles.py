"""Articular profiles: polynomials y = f(x) with value, slope, curvature and a declared domain.

The femoral profile y = f1(x) is given in the femur frame (x, y); the tibial profile
y' = f2(x') in the tibia frame (x', y'). Coefficients are in the plain power basis, ascending:
``f(x) = c[0] + c[1] x + c[2] x**2 + ...`` with x and f in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from .._jit import jit

from ..errors import InputError


@jit
def poly_eval(c, p, n, x):
    """Value and first three derivatives of the ascending-power polynomial ``c[p, :n]`` at ``x``.

    Horner's scheme carried for the derivatives. ``c`` is a
    zero-padded coefficient table (the assembly's profile table), ``p`` the profile's row and
    ``n`` its number of coefficients.
    """
    f = c[p, n - 1]
    d1 = 0.0
    d2 = 0.0
    d3 = 0.0
    for i in range(n - 2, -1, -1):
        d3 = d3 * x + 3.0 * d2
        d2 = d2 * x + 2.0 * d1
        d1 = d1 * x + f
        f = f * x + c[p, i]
    return f, d1, d2, d3


@dataclass(frozen=True)
class PolynomialProfile:
    """A planar articular profile ``y = sum(c[k] x**k)``.

    Parameters
    ----------
    coefficients : ascending power-basis coefficients, ``c[k]`` in m^(1-k); degree >= 1.
    domain : (x_min, x_max) [m] where the polynomial represents the surface (the digitized range).
    """

    coefficients: tuple[float, ...]
    domain: tuple[float, float]

    def __post_init__(self) -> None:
        c = tuple(float(v) for v in self.coefficients)
        object.__setattr__(self, "coefficients", c)
        object.__setattr__(self, "domain", (float(self.domain[0]), float(self.domain[1])))
        if len(c) < 2:
            raise InputError("coefficients", "a profile needs degree >= 1 (at least two coefficients).")
        if not all(math.isfinite(v) for v in c):
            raise InputError("coefficients", "every profile coefficient must be a finite number.")
        lo, hi = self.domain
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise InputError("domain", f"the profile domain must be [x_min, x_max] with x_min < x_max, got {list(self.domain)}.")

    @property
    def degree(self) -> int:
        return len(self.coefficients) - 1

    @property
    def array(self) -> np.ndarray:
        return np.asarray(self.coefficients, dtype=np.float64)

    def evaluate(self, x: float) -> tuple[float, float, float]:
        """Value [m], slope [-] and second derivative [1/m] at ``x`` [m].

        One-off evaluations run :func:`poly_eval`'s own Python source (``py_func``): the
        same algebra, without starting the compiler in processes that never step a model
        (a sweep's client, a model-file check).
        """
        f, d1, d2, _ = poly_eval.py_func(self.array[None, :], 0, len(self.coefficients), float(x))
        return f, d1, d2

    def curvature(self, x: float) -> float:
        """Signed curvature f''/(1+f'^2)^(3/2) [1/m]."""
        _, d1, d2 = self.evaluate(x)
        return d2 / (1.0 + d1 * d1) ** 1.5

    def contains(self, x: float) -> bool:
        return self.domain[0] <= x <= self.domain[1]

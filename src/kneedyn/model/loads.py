"""External loads as functions of time.

A load is a scalar time function: the force F_e(t) [N] perpendicular to the tibial axis through
the tibial centre of mass, or the moment M_e(t) [N m] about it. **Positive values extend the
knee** (the force acts along -x' of the tibia; the moment is clockwise in the femur frame, -z).

Each load reaches the compiled kernel as ``(kind, params, table_t, table_v)``; see
:func:`load_value`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path

import numpy as np
from .._jit import jit

from ..errors import InputError


class LoadKind(IntEnum):
    ZERO = 0
    RECTANGULAR = 1  #: eq. 24
    EXPSINE = 2  #: eq. 25
    TABLE = 3


@jit
def load_value(kind, par, tt, tv, t):
    """Value of a load at time ``t`` [s]. ``par = (amplitude, duration, decay, start)``.

    At a jump of the rectangular pulse (within 1e-9 of its duration) the value is the mean of
    the one-sided limits, so that the trapezoidal impulse of a time step ending or starting on
    the jump is exact and Newmark keeps its second order; a pulse starting at t = 0 is on at
    t = 0 (H(0) = 1), as the initial accelerations need.
    """
    if kind == 1:
        s = t - par[3]
        eps = 1e-9 * par[1]
        if abs(s) <= eps:
            return par[0] if par[3] == 0.0 else 0.5 * par[0]
        if abs(s - par[1]) <= eps:
            return 0.5 * par[0]
        if s > 0.0 and s < par[1]:
            return par[0]
        return 0.0
    if kind == 2:
        s = (t - par[3]) / par[1]
        if s >= 0.0 and s <= 1.0:
            return par[0] * math.exp(-par[2] * s * s) * math.sin(math.pi * s)
        return 0.0
    if kind == 3:
        n = tt.shape[0]
        if t <= tt[0]:
            return tv[0]
        if t >= tt[n - 1]:
            return tv[n - 1]
        lo = 0
        hi = n - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if tt[mid] <= t:
                lo = mid
            else:
                hi = mid
        w = (t - tt[lo]) / (tt[hi] - tt[lo])
        return tv[lo] + w * (tv[hi] - tv[lo])
    return 0.0


@jit
def next_jump(kind, par, t0, t1, eps):
    """The first time in (t0 + eps, t1 - eps) where the load jumps, or -1.0 (rectangular pulses
    jump at their start, when it is > 0, and at their end; the others are continuous)."""
    if kind != 1:
        return -1.0
    for tj in (par[3], par[3] + par[1]):
        if tj > t0 + eps and tj < t1 - eps and (tj > 0.0):
            return tj
    return -1.0


@jit
def load_limits(kind, par, tt, tv, t):
    """(left, right) limits of the load at ``t``: they differ only at a rectangular pulse's jump."""
    if kind == 1:
        eps = 1e-9 * par[1]
        s = t - par[3]
        if abs(s - par[1]) <= eps:
            return par[0], 0.0
        if abs(s) <= eps and par[3] > 0.0:
            return 0.0, par[0]
    v = load_value(kind, par, tt, tv, t)
    return v, v


_EMPTY = np.zeros(1)


class Load:
    """Base of the load time functions. Call it with a time or an array of times [s]."""

    kind: LoadKind = LoadKind.ZERO

    def params(self) -> np.ndarray:
        return np.zeros(4)

    def table(self) -> tuple[np.ndarray, np.ndarray]:
        return _EMPTY, _EMPTY

    def breakpoints(self) -> tuple[float, ...]:
        """Times [s] where the load or its slope jumps (integrators restart there)."""
        return ()

    def kernel_args(self):
        tt, tv = self.table()
        return int(self.kind), self.params(), tt, tv

    def __call__(self, t):
        kind, par, tt, tv = self.kernel_args()
        ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
        out = np.array([load_value(kind, par, tt, tv, float(s)) for s in ts])
        return out if np.ndim(t) else float(out[0])

    def describe(self) -> dict:
        raise NotImplementedError


@dataclass(frozen=True)
class ZeroLoad(Load):
    """No load."""

    kind = LoadKind.ZERO

    def describe(self) -> dict:
        return {"shape": "zero"}


def _check_pulse(amplitude: float, duration: float, start: float) -> None:
    if not math.isfinite(amplitude):
        raise InputError("load.amplitude", f"the amplitude must be a finite number, got {amplitude}.")
    if not (math.isfinite(duration) and duration > 0.0):
        raise InputError("load.duration", f"the pulse duration must be > 0 s, got {duration}.")
    if not (math.isfinite(start) and start >= 0.0):
        raise InputError("load.start", f"the pulse start must be >= 0 s, got {start}.")


@dataclass(frozen=True)
class RectangularPulse(Load):
    """F(t) = A [H(t - s) - H(t - s - t0)] (eq. 24), A [N or N m], t0 [s], start s [s]."""

    amplitude: float
    duration: float
    start: float = 0.0
    kind = LoadKind.RECTANGULAR

    def __post_init__(self) -> None:
        _check_pulse(self.amplitude, self.duration, self.start)

    def params(self) -> np.ndarray:
        return np.array([self.amplitude, self.duration, 0.0, self.start], dtype=np.float64)

    def breakpoints(self) -> tuple[float, ...]:
        return (self.start, self.start + self.duration)

    def describe(self) -> dict:
        return {"shape": "rect", "amplitude": self.amplitude, "duration": self.duration, "start": self.start}


@dataclass(frozen=True)
class ExpSinePulse(Load):
    """F(t) = A exp(-c (t/t0)^2) sin(pi t/t0) for 0 <= t <= t0, 0 after (eq. 25, data sheet form).

    ``decay`` c = 4.73 (transcribed); the squared exponent and the sine argument are the data
    sheet's reconstruction.
    """

    amplitude: float
    duration: float
    decay: float = 4.73
    start: float = 0.0
    kind = LoadKind.EXPSINE

    def __post_init__(self) -> None:
        _check_pulse(self.amplitude, self.duration, self.start)
        if not (math.isfinite(self.decay) and self.decay >= 0.0):
            raise InputError("load.decay", f"the decay constant must be >= 0, got {self.decay}.")

    def params(self) -> np.ndarray:
        return np.array([self.amplitude, self.duration, self.decay, self.start], dtype=np.float64)

    def breakpoints(self) -> tuple[float, ...]:
        return (self.start, self.start + self.duration)

    def describe(self) -> dict:
        return {"shape": "expsine", "amplitude": self.amplitude, "duration": self.duration,
                "decay": self.decay, "start": self.start}


@dataclass(frozen=True)
class TabulatedLoad(Load):
    """Piecewise-linear load through (t [s], value) points; the end values hold outside them."""

    times: tuple[float, ...]
    values: tuple[float, ...]
    source: str = field(default="", compare=False)
    kind = LoadKind.TABLE

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=np.float64)
        v = np.asarray(self.values, dtype=np.float64)
        where = self.source or "load table"
        if t.ndim != 1 or t.shape != v.shape or t.size < 2:
            raise InputError(where, "a load table needs at least two (time, value) rows.")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise InputError(where, "every time and value in the load table must be a finite number.")
        if np.any(np.diff(t) <= 0.0):
            raise InputError(where, "the times in the load table must be strictly increasing.")
        object.__setattr__(self, "times", tuple(t.tolist()))
        object.__setattr__(self, "values", tuple(v.tolist()))

    @classmethod
    def from_csv(cls, path: str | Path) -> "TabulatedLoad":
        """Read a two-column CSV (time [s], value [N or N m]); a header row is allowed."""
        from ..tables import read_two_columns

        arr = read_two_columns(path, "(time, value)")
        return cls(tuple(arr[:, 0]), tuple(arr[:, 1]), source=str(path))

    def table(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.times), np.asarray(self.values)

    def breakpoints(self) -> tuple[float, ...]:
        return tuple(self.times)

    def describe(self) -> dict:
        return {"shape": "table", "source": self.source, "times": list(self.times), "values": list(self.values)}

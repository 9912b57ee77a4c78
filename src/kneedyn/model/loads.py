"""External loads: time histories (the load shapes) and the body loads they drive.

A time history is a scalar function of time (:class:`Load` and its shapes, registered in
:class:`LoadShape` and :data:`SHAPES`). A **body load** (:class:`BodyLoad`) applies a history to
a body: a force of that magnitude along a body-fixed direction through a body-fixed point, or a
moment. The paper's load is a force perpendicular to the tibial axis through the tibial centre
of mass (direction -x') and a moment about it; **positive values extend the knee** (the force
acts along -x' of the tibia; the moment is clockwise in the femur frame, -z).

A history reaches the compiled assembly as a row of the load table: its shape, a parameter row
``(amplitude, duration, decay, start)`` and, for tables, its (t, value) points; see
:func:`load_value`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path

import numpy as np
from .._jit import jit, jit_inner

from ..errors import InputError, check_name, check_number
from .ligaments import add_tension, two_point_geometry


class LoadShape(IntEnum):
    """The time-history shapes (the registry): ``key`` is the one name used by the CLI, model,
    study and result files."""

    NONE = 0
    RECT = 1  #: rectangular pulse, eq. 24
    EXPSINE = 2  #: exponentially decaying sine pulse, eq. 25
    TABLE = 3  #: piecewise linear through (t, value) points

    @property
    def key(self) -> str:
        return self.name.lower()

    @classmethod
    def from_key(cls, key: str, field: str = "shape") -> "LoadShape":
        try:
            return cls[key.upper()]
        except KeyError:
            raise InputError(field, f"unknown load shape {key!r}; known shapes: {', '.join(m.key for m in cls)}.") from None


class BodyLoadKind(IntEnum):
    """How a body load acts (the registry of load kinds)."""

    FORCE = 0  #: magnitude x body-fixed unit direction, through a body-fixed point
    MOMENT = 1  #: magnitude x sign (-1: positive extends, the paper's convention)
    LINE = 2  #: magnitude pulling a body point toward a femur-fixed point (a tendon or muscle line)

    @property
    def keys(self) -> tuple[str, ...]:
        """The geometry keys a load of this kind takes in model files (each a pair [m] or a unit
        direction; a line's body point is ``tibia`` on the tibia, ``point`` on the patella)."""
        return GEOMETRY_KEYS[self]


#: the geometry each load kind declares (its keys in model files), once
GEOMETRY_KEYS: dict[BodyLoadKind, tuple[str, ...]] = {
    BodyLoadKind.FORCE: ("direction", "point"),
    BodyLoadKind.MOMENT: (),
    BodyLoadKind.LINE: ("tibia", "point", "femur"),
}


#: geometry row of a body load: (direction x', direction y', point x', point y') for a force,
#: (sign, 0, 0, 0) for a moment, (body point x', y', femur point x, y) for a line
N_LOAD_GEOM = 4


@jit
def load_value(kind, par, k, tt, tv, o0, o1, t):
    """Value of history ``k`` at time ``t`` [s]: ``kind`` its :class:`LoadShape`, ``par[k] =
    (amplitude, duration, decay, start)``, a table's points ``tt[o0:o1]``, ``tv[o0:o1]``.

    At a jump of the rectangular pulse (within 1e-9 of its duration) the value is the mean of
    the one-sided limits, so that the trapezoidal impulse of a time step ending or starting on
    the jump is exact and Newmark keeps its second order; a pulse starting at t = 0 is on at
    t = 0 (H(0) = 1), as the initial accelerations need.
    """
    if kind == LoadShape.RECT:
        amp = par[k, 0]
        dur = par[k, 1]
        t_on = par[k, 3]
        s = t - t_on
        eps = 1e-9 * dur
        if abs(s) <= eps:
            return amp if t_on == 0.0 else 0.5 * amp
        if abs(s - dur) <= eps:
            return 0.5 * amp
        if s > 0.0 and s < dur:
            return amp
        return 0.0
    if kind == LoadShape.EXPSINE:
        s = (t - par[k, 3]) / par[k, 1]
        if s >= 0.0 and s <= 1.0:
            return par[k, 0] * math.exp(-par[k, 2] * s * s) * math.sin(math.pi * s)
        return 0.0
    if kind == LoadShape.TABLE:
        # par[k, 0] = 1: the end values hold outside the table; 0: the value is zero there, so a
        # non-zero end value is a jump, taken at the mean of its one-sided limits as above
        hold = par[k, 0] != 0.0
        ta = tt[o0]
        tb = tt[o1 - 1]
        eps = 1e-9 * (tb - ta)
        if t < ta - eps:
            return tv[o0] if hold else 0.0
        if t > tb + eps:
            return tv[o1 - 1] if hold else 0.0
        if abs(t - ta) <= eps:
            return tv[o0] if hold or ta == 0.0 else 0.5 * tv[o0]
        if abs(t - tb) <= eps:
            return tv[o1 - 1] if hold else 0.5 * tv[o1 - 1]
        lo = o0
        hi = o1 - 1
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
def next_jump(kind, par, k, tt, tv, o0, o1, t0, t1, eps):
    """The first time in (t0 + eps, t1 - eps) where history ``k`` jumps, or -1.0: a rectangular
    pulse at its start, when it is > 0, and at its end; a table that is zero outside its points
    at a non-zero first value (time > 0) and last value; the other shapes are continuous."""
    if kind == LoadShape.RECT:
        ta = par[k, 3]
        tb = par[k, 3] + par[k, 1]
    elif kind == LoadShape.TABLE and par[k, 0] == 0.0:
        ta = tt[o0] if tv[o0] != 0.0 else -1.0
        tb = tt[o1 - 1] if tv[o1 - 1] != 0.0 else -1.0
    else:
        return -1.0
    if ta > t0 + eps and ta < t1 - eps and ta > 0.0:
        return ta
    if tb > t0 + eps and tb < t1 - eps and tb > 0.0:
        return tb
    return -1.0


@jit
def load_limits(kind, par, k, tt, tv, o0, o1, t):
    """(left, right) limits of history ``k`` at ``t``: they differ only at a jump (see
    :func:`next_jump`)."""
    if kind == LoadShape.RECT:
        eps = 1e-9 * par[k, 1]
        s = t - par[k, 3]
        if abs(s - par[k, 1]) <= eps:
            return par[k, 0], 0.0
        if abs(s) <= eps and par[k, 3] > 0.0:
            return 0.0, par[k, 0]
    if kind == LoadShape.TABLE and par[k, 0] == 0.0:
        eps = 1e-9 * (tt[o1 - 1] - tt[o0])
        if abs(t - tt[o1 - 1]) <= eps:
            return tv[o1 - 1], 0.0
        if abs(t - tt[o0]) <= eps and tt[o0] > 0.0:
            return 0.0, tv[o0]
    v = load_value(kind, par, k, tt, tv, o0, o1, t)
    return v, v


_EMPTY = np.zeros(1)

#: what a load table is outside its points
OUTSIDE = ("zero", "hold")


class Load:
    """Base of the load time functions. Call it with a time or an array of times [s]."""

    kind: LoadShape = LoadShape.NONE

    def params(self) -> np.ndarray:
        return np.zeros(4)

    def table(self) -> tuple[np.ndarray, np.ndarray]:
        return _EMPTY, _EMPTY

    def breakpoints(self) -> tuple[float, ...]:
        """Times [s] where the load or its slope jumps (integrators restart there)."""
        return ()

    def __call__(self, t):
        """The value at ``t`` [s] (the compiled law's own Python source: no compilation)."""
        tt, tv = self.table()
        par = self.params()[None, :]
        ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
        out = np.array([load_value.py_func(int(self.kind), par, 0, tt, tv, 0, tt.shape[0], float(s)) for s in ts])
        return out if np.ndim(t) else float(out[0])

    def describe(self) -> dict:
        raise NotImplementedError


@dataclass(frozen=True)
class ZeroLoad(Load):
    """No load."""

    kind = LoadShape.NONE

    def describe(self) -> dict:
        return {"shape": LoadShape.NONE.key}


def _check_pulse(amplitude: float, duration: float, start: float) -> None:
    for name, v in (("amplitude", amplitude), ("duration", duration), ("start", start)):
        check_number(v, f"load.{name}")
    if not math.isfinite(amplitude):
        raise InputError("load.amplitude", f"the amplitude must be a finite number, got {amplitude}.")
    if not (math.isfinite(duration) and duration > 0.0):
        raise InputError("load.duration", f"the pulse duration must be a finite number > 0 s, got {duration}.")
    if not (math.isfinite(start) and start >= 0.0):
        raise InputError("load.start", f"the pulse start must be a finite number >= 0 s, got {start}.")


@dataclass(frozen=True)
class RectangularPulse(Load):
    """F(t) = A [H(t - s) - H(t - s - t0)] (eq. 24), A [N or N m], t0 [s], start s [s]."""

    amplitude: float
    duration: float
    start: float = 0.0
    kind = LoadShape.RECT

    def __post_init__(self) -> None:
        _check_pulse(self.amplitude, self.duration, self.start)

    def params(self) -> np.ndarray:
        return np.array([self.amplitude, self.duration, 0.0, self.start], dtype=np.float64)

    def breakpoints(self) -> tuple[float, ...]:
        return (self.start, self.start + self.duration)

    def describe(self) -> dict:
        return {"shape": LoadShape.RECT.key, "amplitude": self.amplitude, "duration": self.duration, "start": self.start}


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
    kind = LoadShape.EXPSINE

    def __post_init__(self) -> None:
        _check_pulse(self.amplitude, self.duration, self.start)
        if not (math.isfinite(self.decay) and self.decay >= 0.0):
            raise InputError("load.decay", f"the decay constant must be >= 0, got {self.decay}.")

    def params(self) -> np.ndarray:
        return np.array([self.amplitude, self.duration, self.decay, self.start], dtype=np.float64)

    def breakpoints(self) -> tuple[float, ...]:
        return (self.start, self.start + self.duration)

    def describe(self) -> dict:
        return {"shape": LoadShape.EXPSINE.key, "amplitude": self.amplitude, "duration": self.duration,
                "decay": self.decay, "start": self.start}


@dataclass(frozen=True)
class TabulatedLoad(Load):
    """Piecewise-linear load through (t [s], value) points.

    ``outside`` says what the load is before the first and after the last point: ``"zero"``
    (the default: a table describes a pulse, and a non-zero end value is a jump, which the
    stepper lands on) or ``"hold"`` (the end values hold forever).
    """

    times: tuple[float, ...]
    values: tuple[float, ...]
    source: str = field(default="", compare=False)
    outside: str = "zero"
    kind = LoadShape.TABLE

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
        if self.outside not in OUTSIDE:
            raise InputError(f"{where}: outside", f"the value outside a load table is one of {', '.join(OUTSIDE)}, "
                             f"got {self.outside!r}.")
        object.__setattr__(self, "times", tuple(t.tolist()))
        object.__setattr__(self, "values", tuple(v.tolist()))

    @classmethod
    def from_csv(cls, path: str | Path, outside: str = "zero") -> "TabulatedLoad":
        """Read a two-column CSV (time [s], value [N or N m]); a header row is allowed."""
        from ..tables import read_two_columns

        arr = read_two_columns(path, "(time, value)")
        return cls(tuple(arr[:, 0]), tuple(arr[:, 1]), source=str(path), outside=outside)

    def params(self) -> np.ndarray:
        return np.array([1.0 if self.outside == "hold" else 0.0, 0.0, 0.0, 0.0])

    def table(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.times), np.asarray(self.values)

    def breakpoints(self) -> tuple[float, ...]:
        return tuple(self.times)

    def describe(self) -> dict:
        return {"shape": LoadShape.TABLE.key, "source": self.source, "outside": self.outside, "times": list(self.times),
                "values": list(self.values)}


#: the registry of load shapes: key -> class (``none`` is :class:`ZeroLoad`)
SHAPES: dict[str, type[Load]] = {
    LoadShape.NONE.key: ZeroLoad,
    LoadShape.RECT.key: RectangularPulse,
    LoadShape.EXPSINE.key: ExpSinePulse,
    LoadShape.TABLE.key: TabulatedLoad,
}

#: human-readable names of the shapes, for figure titles and reports
SHAPE_LABELS = {LoadShape.NONE.key: "no load", LoadShape.RECT.key: "rectangular", LoadShape.EXPSINE.key: "exp-sine",
                LoadShape.TABLE.key: "tabulated"}


def pulse(shape: str, amplitude: float, duration: float, decay: float = 4.73, start: float = 0.0) -> Load:
    """The pulse of a registered shape by its key (``rect`` or ``expsine``; ``none``: no load)."""
    kind = LoadShape.from_key(shape, "load.shape")
    if kind == LoadShape.NONE:
        return ZeroLoad()
    if kind == LoadShape.RECT:
        return RectangularPulse(amplitude, duration, start=start)
    if kind == LoadShape.EXPSINE:
        return ExpSinePulse(amplitude, duration, decay=decay, start=start)
    raise InputError("load.shape", "a tabulated load needs its (time, value) points: use TabulatedLoad.")


@jit_inner
def add_body_load(kind, body, geom, k, mag, q, cs, Q, K, with_tangent):
    """Add body load ``mag`` [N or N m] on ``body`` to Q, and -dQ/dq to K (``q``: coordinates,
    ``cs[b]``: cos and sin of each body's rotation).

    FORCE: f = mag T(theta) e' at the body point p' (e' = geom[k, 0:2], p' = geom[k, 2:4]),
    with the moment rho x f, rho = T(theta) p'; MOMENT: mag * geom[k, 0] about z.
    """
    b = 3 * body
    if kind == BodyLoadKind.MOMENT:
        Q[b + 2] += mag * geom[k, 0]
        return
    if kind == BodyLoadKind.LINE:
        if mag != 0.0:
            # the ground as np.int64, not the literal -1: a literal compiled the geometry and the
            # tension a second time, for this call alone (one typing, as the ligaments')
            ground = np.int64(-1)
            rax, ray, rbx, rby, dx, dy, L, _ = two_point_geometry(q, q, cs, body, geom[k, 0], geom[k, 1], ground, geom[k, 2],
                                                                  geom[k, 3], np.bool_(False))
            add_tension(mag, 0.0, 0.0, body, ground, rax, ray, rbx, rby, dx, dy, L, q, Q, K, K, with_tangent)
        return
    ca = cs[body, 0]
    sa = cs[body, 1]
    ex = ca * geom[k, 0] - sa * geom[k, 1]
    ey = sa * geom[k, 0] + ca * geom[k, 1]
    fx = mag * ex
    fy = mag * ey
    Q[b] += fx
    Q[b + 1] += fy
    px = geom[k, 2]
    py = geom[k, 3]
    has_arm = px != 0.0 or py != 0.0
    if has_arm:
        rx = ca * px - sa * py
        ry = sa * px + ca * py
        Q[b + 2] += rx * fy - ry * fx
    if not with_tangent:
        return
    # d f / d theta = mag (-ey, ex); the moment rho x f = mag p' x e' does not change with theta
    K[b, b + 2] -= -mag * ey
    K[b + 1, b + 2] -= mag * ex


@dataclass(frozen=True)
class BodyLoad:
    """A time history applied to a moving body.

    Parameters
    ----------
    name : the column of its magnitude in results (``F_ext``, ``M_ext`` for the paper's loads).
    history : the time history (magnitude [N] for a force, [N m] for a moment).
    kind : :class:`BodyLoadKind`.
    body : index of the moving body (0: the tibia).
    direction : unit direction (x', y') in the body frame of a force (the paper: (-1, 0),
        which extends the knee for positive magnitudes); for a moment, (sign, 0) with sign -1:
        positive extends.
    point : (x', y') [m] point of application of a force in the body frame (default: the
        centre of mass); for a line, the body point that is pulled.
    femur : (x, y) [m] for a line: the femur-fixed point the body point is pulled toward.
    """

    name: str
    history: Load
    kind: BodyLoadKind = BodyLoadKind.FORCE
    body: int = 0
    direction: tuple[float, float] = (-1.0, 0.0)
    point: tuple[float, float] = (0.0, 0.0)
    femur: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if not isinstance(self.history, Load):
            raise InputError(f"loads.{self.name}", f"expected a kneedyn load history (RectangularPulse, ExpSinePulse, "
                             f"TabulatedLoad), got {type(self.history).__name__}.")
        check_name(self.name, "loads.name")
        try:
            object.__setattr__(self, "kind", BodyLoadKind(self.kind))
        except ValueError:
            raise InputError(f"loads.{self.name}.kind", f"expected a BodyLoadKind (force, moment, line), got {self.kind!r}.") from None
        if isinstance(self.body, bool) or not isinstance(self.body, (int, np.integer)):
            raise InputError(f"loads.{self.name}.body", f"the body is an index (0: the tibia), got {self.body!r}.")
        try:
            d = tuple(float(v) for v in self.direction)
            p = tuple(float(v) for v in self.point)
            f = tuple(float(v) for v in self.femur)
        except (TypeError, ValueError):
            raise InputError(f"loads.{self.name}", "direction, point and femur must be two finite numbers each.") from None
        if len(d) != 2 or len(p) != 2 or len(f) != 2 or not all(math.isfinite(v) for v in (*d, *p, *f)):
            raise InputError(f"loads.{self.name}", "direction, point and femur must be two finite numbers each.")
        object.__setattr__(self, "femur", f)
        if self.kind == BodyLoadKind.FORCE and abs(math.hypot(*d) - 1.0) > 1e-12:
            n = math.hypot(*d)
            if n == 0.0:
                raise InputError(f"loads.{self.name}.direction", "the direction of a force must not be zero.")
            d = (d[0] / n, d[1] / n)
        object.__setattr__(self, "direction", d)
        object.__setattr__(self, "point", p)

    @property
    def unit(self) -> str:
        return "N m" if self.kind == BodyLoadKind.MOMENT else "N"

    def geometry(self) -> np.ndarray:
        if self.kind == BodyLoadKind.MOMENT:
            return np.array([self.direction[0], 0.0, 0.0, 0.0])
        if self.kind == BodyLoadKind.LINE:
            return np.array([*self.point, *self.femur])
        return np.array([*self.direction, *self.point])

    def describe(self) -> dict:
        out = {"kind": self.kind.name.lower(), "body": self.body, **self.history.describe()}
        if self.kind == BodyLoadKind.FORCE:
            out.update(direction=list(self.direction), point_m=list(self.point))
        elif self.kind == BodyLoadKind.LINE:
            out.update(point_m=list(self.point), femur_m=list(self.femur))
        else:
            out.update(sign=self.direction[0])
        return out


def paper_force(history: Load) -> BodyLoad:
    """The paper's force: perpendicular to the tibial axis (-x') through its centre of mass."""
    return BodyLoad("F_ext", history, BodyLoadKind.FORCE, 0, (-1.0, 0.0), (0.0, 0.0))


def paper_moment(history: Load) -> BodyLoad:
    """The paper's moment about the tibial centre of mass; positive extends."""
    return BodyLoad("M_ext", history, BodyLoadKind.MOMENT, 0, (-1.0, 0.0), (0.0, 0.0))

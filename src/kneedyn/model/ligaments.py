"""Ligament laws and the two-point force element they act through.

The paper's law (eq. 12): F = K (L - l0)**2 for L > l0, F = 0 otherwise, with l0 the length at
the starting configuration (zero initial strain). A ligament may carry a ``prestrain`` e0, in
which case l0 = L_start / (1 + e0).

**Registry.** :class:`LigamentLaw` is the one list of laws: its member name, lower-cased, is the
law's name everywhere (model files, result metadata, reports); the compiled kernel switches on
the member itself. A law's parameters travel as one row of ``N_LAW_PARAMS`` floats. A new law
is a member, a branch in :func:`law_force` and :func:`law_energy`, and its parameters declared
once in :data:`LAW_PARAMETERS` (name, unit, bounds, default, slot in the row: :class:`~.params.Param`).
The element's checks and row, the model file's keys and units, the result record, ``describe``,
the OpenSim mapping and the sweep paths follow from that declaration.

**Element.** :func:`add_two_point` is a tension element between a point of body ``a`` and a
point of body ``b`` (either may be the ground, body -1): its generalized forces on both bodies
and their derivatives with respect to the coordinates (and, for rate-dependent laws, the
velocities), written into the global arrays at the bodies' indices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from .._jit import jit, jit_inner, jit_ir

from ..errors import InputError
from .params import Param, by_name, from_record, record, row


class LigamentLaw(IntEnum):
    """Force-elongation law of a ligament (the registry of laws)."""

    QUADRATIC = 0  #: F = K (L - l0)^2, L > l0 (Moeinzadeh et al. 1983, eq. 12)
    BLANKEVOORT1991 = 1  #: toe region and linear part in strain, with damping (Blankevoort et al. 1991)

    @property
    def key(self) -> str:
        """The law's name in model files and result metadata."""
        return self.name.lower()

    @property
    def rate_dependent(self) -> bool:
        """The law's force depends on the lengthening rate (damping)."""
        return self == LigamentLaw.BLANKEVOORT1991

    @property
    def parameters(self) -> tuple[Param, ...]:
        """The law's parameters (its row), as :data:`LAW_PARAMETERS` declares them."""
        return LAW_PARAMETERS[self]

    @property
    def references(self) -> tuple[Param, ...]:
        """How an element of this law gives its slack length (:data:`REFERENCES`, its file keys)."""
        return REFERENCES[self]

    @classmethod
    def from_key(cls, key: str) -> "LigamentLaw":
        try:
            return cls[key.upper()]
        except KeyError:
            raise InputError("law", f"unknown ligament law {key!r}; known laws: {', '.join(m.key for m in cls)}.") from None


N_LAW_PARAMS = 4

# ---------------------------------------------------------------- the declaration, once per law
#: a law's parameters: each one's name, unit, bounds, default, slot in the row (``par[m, slot]``
#: in :func:`law_force`), record key and OpenSim property. Nothing else lists them.
LAW_PARAMETERS: dict[LigamentLaw, tuple[Param, ...]] = {
    LigamentLaw.QUADRATIC: (
        Param("stiffness", "N/m^2", slot=0, lower=0.0, lower_open=True, symbol="K", record="stiffness_N_per_m2",
              doc="K of F = K (L - l0)^2 (the paper: 15 N/mm^2 = 15e6 N/m^2)"),
    ),
    LigamentLaw.BLANKEVOORT1991: (
        Param("stiffness", "N", slot=0, lower=0.0, lower_open=True, symbol="k", note_unit="N per unit strain",
              osim="linear_stiffness", doc="k [N per unit strain], the slope of the linear part"),
        Param("transition_strain", "1", slot=1, lower=0.0, lower_open=True, default=0.06, symbol="e_t",
              osim="transition_strain", doc="e_t, the end of the toe region"),
        Param("damping", "N s", slot=2, lower=0.0, default=0.0, symbol="c", record="damping_N_s",
              osim="damping_coefficient", doc="c [N s per unit strain] (0: none)"),
    ),
}


def _references(strain_key: str) -> tuple[Param, ...]:
    return (
        Param("prestrain", "1", lower=-1.0, lower_open=True, default=0.0, symbol="e_r", key=strain_key,
              doc="the reference strain at the start: l0 = L_start / (1 + e_r)"),
        Param("reference_force", "N", lower=0.0, optional=True, record="reference_force_N",
              doc="the tension at the start (l0 from the inverse of the force-length curve)"),
        Param("slack_length", "m", lower=0.0, lower_open=True, optional=True, record="slack_length_m", doc="l0 itself"),
    )


#: how an element gives its slack length, per law (at most one of them; the strain's file key
#: is ``prestrain`` for the paper's law and ``reference_strain`` for Blankevoort's)
REFERENCES: dict[LigamentLaw, tuple[Param, ...]] = {
    LigamentLaw.QUADRATIC: _references("prestrain"),
    LigamentLaw.BLANKEVOORT1991: _references("reference_strain"),
}
#: the patellar tendon's references: its table names the strain ``reference_strain`` whatever its law
TENDON_REFERENCES: tuple[Param, ...] = _references("reference_strain")


def every_parameter() -> dict[str, Param]:
    """Each parameter name any law declares (its first declaration), then the references."""
    out: dict[str, Param] = {}
    for law in LigamentLaw:
        for p in (*law.parameters, *law.references):
            out.setdefault(p.name, p)
    return out
#: strain [-] over which the damping of ``blankevoort1991`` is phased in (OpenSim's
#: Blankevoort1991Ligament uses the same 0.01 and the same quintic smooth step)
DAMPING_PHASE_IN = 0.01


@jit
def law_force(law, par, m, length, rate, l0):
    """Tension F [N], dF/dL [N/m] and dF/dL' [N s/m] of element ``m`` (parameters ``par[m]``) at
    length ``length`` [m] and lengthening rate ``rate`` [m/s] for slack length ``l0`` [m]."""
    stretch = length - l0
    if stretch <= 0.0:
        return 0.0, 0.0, 0.0
    if law == LigamentLaw.QUADRATIC:
        k = par[m, 0]
        return k * stretch * stretch, 2.0 * k * stretch, 0.0
    if law == LigamentLaw.BLANKEVOORT1991:
        k = par[m, 0]
        et = par[m, 1]
        c = par[m, 2]
        eps = stretch / l0
        if eps < et:
            fs = 0.5 * k / et * eps * eps
            dfs = k / et * eps
        else:
            fs = k * (eps - 0.5 * et)
            dfs = k
        erate = rate / l0
        if c > 0.0 and erate > 0.0:
            # damping phased in over 0 < eps < DAMPING_PHASE_IN by the quintic smooth step
            # 10 s^3 - 15 s^4 + 6 s^5 (OpenSim's Blankevoort1991Ligament uses the same)
            s = eps / DAMPING_PHASE_IN
            w = 1.0
            dw = 0.0
            if s < 1.0:
                w = s * s * s * (10.0 + s * (6.0 * s - 15.0))
                dw = 30.0 * s * s * (1.0 - s) * (1.0 - s) / DAMPING_PHASE_IN
            return fs + c * erate * w, (dfs + c * erate * dw) / l0, c * w / l0
        return fs, dfs / l0, 0.0
    return np.nan, np.nan, np.nan


@jit
def law_energy(law, par, m, length, l0):
    """Strain energy [J] stored at length ``length`` [m]: the integral of the elastic F dL from l0."""
    stretch = length - l0
    if stretch <= 0.0:
        return 0.0
    if law == LigamentLaw.QUADRATIC:
        return par[m, 0] * stretch * stretch * stretch / 3.0
    if law == LigamentLaw.BLANKEVOORT1991:
        k = par[m, 0]
        et = par[m, 1]
        eps = stretch / l0
        if eps < et:
            return l0 * k * eps * eps * eps / (6.0 * et)
        return l0 * k * (et * et / 6.0 + 0.5 * (eps * eps - et * et) - 0.5 * et * (eps - et))
    return np.nan


@jit
def lever(q, cs, body, px, py):
    """Lever arm rho = T(theta) p [m] of body point p = (px, py) (local) and the body's origin;
    ``cs[b] = (cos, sin)`` of each body's rotation; the ground (body -1) has the identity frame
    and origin 0."""
    if body < 0:
        return px, py, 0.0, 0.0
    ca = cs[body, 0]
    sa = cs[body, 1]
    b = 3 * body
    return ca * px - sa * py, sa * px + ca * py, q[b], q[b + 1]


@jit
def two_point_geometry(q, v, cs, ba, pax, pay, bb, pbx, pby, with_rate):
    """Geometry of a two-point element from body ``ba`` point ``pa`` to body ``bb`` point ``pb``.

    Returns (rax, ray, rbx, rby, dx, dy, L, Ldot): the lever arms of both points, the vector
    d = P_b - P_a [m], its length L [m] and, when ``with_rate``, the lengthening rate L' [m/s]
    (else 0).
    """
    rax, ray, xa, ya = lever(q, cs, ba, pax, pay)
    rbx, rby, xb, yb = lever(q, cs, bb, pbx, pby)
    dx = (rbx + xb) - xa - rax if bb >= 0 else rbx - xa - rax
    dy = (rby + yb) - ya - ray if bb >= 0 else rby - ya - ray
    L = math.sqrt(dx * dx + dy * dy)
    if not with_rate:
        return rax, ray, rbx, rby, dx, dy, L, 0.0
    vdx, vdy = relative_velocity(v, ba, bb, rax, ray, rbx, rby)
    return rax, ray, rbx, rby, dx, dy, L, (dx * vdx + dy * vdy) / L


@jit_inner
def relative_velocity(v, ba, bb, rax, ray, rbx, rby):
    """d' = v_b + w_b x rho_b - v_a - w_a x rho_a [m/s], the rate of d = P_b - P_a."""
    vdx = 0.0
    vdy = 0.0
    if ba >= 0:
        i = 3 * ba
        vdx -= v[i] - v[i + 2] * ray
        vdy -= v[i + 1] + v[i + 2] * rax
    if bb >= 0:
        i = 3 * bb
        vdx += v[i] - v[i + 2] * rby
        vdy += v[i + 1] + v[i + 2] * rbx
    return vdx, vdy


@jit_ir
def _dd_dq(side, j, rax, ray, rbx, rby):
    """d(P_b - P_a)/dq_j for coordinate j (x, y, theta) of body a (side 0) or b (side 1)."""
    sgn = -1.0 if side == 0 else 1.0
    if j == 0:
        return sgn, 0.0
    if j == 1:
        return 0.0, sgn
    if side == 0:
        return -sgn * ray, sgn * rax
    return -sgn * rby, sgn * rbx


@jit_inner
def _add_along(ba, bb, rax, ray, rbx, rby, ux, uy, g, M, col):
    """-d/dq_col of the generalized forces of a tension change g [N] along u, into column col."""
    if ba >= 0:
        i = 3 * ba
        M[i, col] -= g * ux
        M[i + 1, col] -= g * uy
        M[i + 2, col] -= g * (rax * uy - ray * ux)
    if bb >= 0:
        i = 3 * bb
        M[i, col] += g * ux
        M[i + 1, col] += g * uy
        M[i + 2, col] += g * (rbx * uy - rby * ux)


@jit_inner
def add_two_point(law, par, m, l0, ba, pax, pay, bb, pbx, pby, q, v, cs, Q, K, C, with_tangent, with_rate):
    """Add the tension element's generalized forces to Q and -dQ/dq to K, -dQ/dq' to C.

    The tension F acts on body ``a`` along u = d / L (toward P_b) and on body ``b`` along -u.
    K and C are the residual's tangent blocks (rows and columns of the body coordinates), so
    the element subtracts its derivatives. ``cs``: (cos, sin) of each body's rotation;
    ``with_rate``: the law depends on L' (which is then computed). Returns (F, L, L').
    """
    rax, ray, rbx, rby, dx, dy, L, Ld = two_point_geometry(q, v, cs, ba, pax, pay, bb, pbx, pby, with_rate)
    F, dF, dFv = law_force(law, par, m, L, Ld, l0)
    if F == 0.0 and dF == 0.0 and dFv == 0.0:
        return F, L, Ld
    add_tension(F, dF, dFv, ba, bb, rax, ray, rbx, rby, dx, dy, L, v, Q, K, C, with_tangent)
    return F, L, Ld


@jit_inner
def add_tension(F, dF, dFv, ba, bb, rax, ray, rbx, rby, dx, dy, L, v, Q, K, C, with_tangent):
    """A tension F [N] between the points of :func:`two_point_geometry`, with dF/dL and dF/dL':
    its generalized forces into Q, -dQ/dq into K and -dQ/dq' into C (tendon and muscle lines
    use it with their own F)."""
    ux = dx / L
    uy = dy / L
    fx = F * ux
    fy = F * uy
    if ba >= 0:
        i = 3 * ba
        Q[i] += fx
        Q[i + 1] += fy
        Q[i + 2] += rax * fy - ray * fx
    if bb >= 0:
        i = 3 * bb
        Q[i] -= fx
        Q[i + 1] -= fy
        Q[i + 2] -= rbx * fy - rby * fx
    if not with_tangent:
        return
    # df/dd = dF u u^T + F/L (I - u u^T); dd/dq_a = -(e_x, e_y, w x rho_a), dd/dq_b = +(...).
    # With a rate law F also depends on L' = u . d': dL'/dq'_j = u . dd/dq_j (into C), and
    # dL'/dq_j = (du/dq_j) . d' + u . dd'/dq_j with du/dq_j = (I - u u^T) dd/dq_j / L (into K).
    g = F / L
    sxx = dF * ux * ux + g * (1.0 - ux * ux)
    syy = dF * uy * uy + g * (1.0 - uy * uy)
    sxy = (dF - g) * ux * uy
    vdx = 0.0
    vdy = 0.0
    if dFv != 0.0:
        vdx, vdy = relative_velocity(v, ba, bb, rax, ray, rbx, rby)
    for side in range(2):
        bj = ba if side == 0 else bb
        if bj < 0:
            continue
        for j in range(3):
            ddx, ddy = _dd_dq(side, j, rax, ray, rbx, rby)
            dfx = sxx * ddx + sxy * ddy
            dfy = sxy * ddx + syy * ddy
            col = 3 * bj + j
            if ba >= 0:
                i = 3 * ba
                K[i, col] -= dfx
                K[i + 1, col] -= dfy
                dmz = rax * dfy - ray * dfx
                if side == 0 and j == 2:  # d rho_a / d theta_a = (-ray, rax)
                    dmz += -ray * fy - rax * fx
                K[i + 2, col] -= dmz
            if bb >= 0:
                i = 3 * bb
                K[i, col] += dfx
                K[i + 1, col] += dfy
                dmz = rbx * dfy - rby * dfx
                if side == 1 and j == 2:
                    dmz += -rby * fy - rbx * fx
                K[i + 2, col] += dmz
            if dFv != 0.0:
                ud = ux * ddx + uy * ddy
                dLd_dq = ((ddx - ux * ud) * vdx + (ddy - uy * ud) * vdy) / L
                if j == 2:  # d(w x rho)/d theta = -w rho, with the sign of the side
                    w = v[3 * bj + 2]
                    if side == 0:
                        dLd_dq += w * (ux * rax + uy * ray)
                    else:
                        dLd_dq -= w * (ux * rbx + uy * rby)
                _add_along(ba, bb, rax, ray, rbx, rby, ux, uy, dFv * ud, C, col)
                _add_along(ba, bb, rax, ray, rbx, rby, ux, uy, dFv * dLd_dq, K, col)


@dataclass(frozen=True)
class Ligament:
    """One ligament, or one fibre of a ligament bundle.

    Parameters
    ----------
    name : short name (``MC``, ``LC``, ``AC``, ``PC`` or any other); columns are ``F_<name>``.
    stiffness : the quadratic law's K [N/m^2] (15 N/mm^2 = 15e6 N/m^2), or the
        ``blankevoort1991`` law's k [N per unit strain].
    tibia : (x', y') [m] attachment in the tibia frame.
    femur : (x, y) [m] attachment in the femur frame.
    prestrain : the reference strain e_r [-] at the starting configuration, l0 = L_start / (1 + e_r)
        (the paper: 0); model files call it ``prestrain`` (quadratic) or ``reference_strain``.
    law : the force-elongation law.
    transition_strain : e_t [-] of ``blankevoort1991``, the end of the toe region (0.06).
    damping : c [N s per unit strain] of ``blankevoort1991`` (0: none).
    reference_force : the tension [N] at the starting configuration (instead of a strain): l0
        from the inverse of the force-length curve.
    slack_length : l0 [m] itself (instead of a strain or force).
    bundle : the ligament this fibre belongs to; the table gets ``F_<bundle>``, the sum.
    """

    name: str
    stiffness: float
    tibia: tuple[float, float]
    femur: tuple[float, float]
    prestrain: float = 0.0
    law: LigamentLaw = LigamentLaw.QUADRATIC
    transition_strain: float = every_parameter()["transition_strain"].default  # type: ignore[assignment]
    damping: float = every_parameter()["damping"].default  # type: ignore[assignment]
    reference_force: float | None = None
    slack_length: float | None = None
    bundle: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "tibia", (float(self.tibia[0]), float(self.tibia[1])))
        object.__setattr__(self, "femur", (float(self.femur[0]), float(self.femur[1])))
        for name in every_parameter():
            if getattr(self, name) is not None:
                object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "law", LigamentLaw(self.law))
        field = f"ligaments.{self.name}"
        if not self.name or not self.name.replace("_", "").isalnum():
            raise InputError("ligaments", f"ligament name {self.name!r} must be letters, digits or '_'.")
        if self.name == "ext":  # F_ext is the external force column
            raise InputError("ligaments.ext", "the name 'ext' is reserved for the external load columns; rename the ligament.")
        if not all(math.isfinite(v) for v in (*self.tibia, *self.femur)):
            raise InputError(f"{field}", "attachment coordinates must be finite numbers of metres.")
        check_law_values(self, field, self.law)
        given = [p.name for p in self.law.references if p.optional and getattr(self, p.name) is not None]
        if len(given) > 1 or (given and self.prestrain != 0.0):
            raise InputError(field, "give one of reference_strain (prestrain), reference_force and slack_length.")
        if self.bundle is not None and (not self.bundle or not self.bundle.replace("_", "").isalnum()):
            raise InputError(f"{field}.bundle", f"bundle name {self.bundle!r} must be letters, digits or '_'.")

    def law_parameters(self) -> np.ndarray:
        """The law's row for the compiled code: each declared parameter at its slot."""
        return np.array(row(self.law.parameters, law_values(self, self.law), N_LAW_PARAMS))

    def record(self) -> dict:
        """What a result file records of the ligament (SI; keys from the declaration)."""
        return {"law": self.law.key, **record(self.law.parameters, law_values(self, self.law)),
                "tibia_m": list(self.tibia), "femur_m": list(self.femur),
                **record(self.law.references, law_values(self, self.law, references=True)),
                **({"bundle": self.bundle} if self.bundle else {})}

    @classmethod
    def from_record(cls, name: str, d: dict) -> "Ligament":
        """The inverse of :meth:`record`."""
        law = LigamentLaw.from_key(d["law"])
        return cls(name=name, tibia=tuple(d["tibia_m"]), femur=tuple(d["femur_m"]), law=law, bundle=d.get("bundle"),
                   **from_record((*law.parameters, *law.references), d))

    def slack_from_start(self, start_length: float) -> float:
        """l0 [m] from the length at the starting configuration and the given reference."""
        if self.slack_length is not None:
            return self.slack_length
        if self.reference_force is None:
            return start_length / (1.0 + self.prestrain)
        f = self.reference_force
        if self.law == LigamentLaw.QUADRATIC:  # F = K (L - l0)^2
            return start_length - math.sqrt(f / self.stiffness)
        k, et = self.stiffness, self.transition_strain  # the inverse of the spring curve
        eps = math.sqrt(2.0 * et * f / k) if f <= 0.5 * k * et else f / k + 0.5 * et
        return start_length / (1.0 + eps)

    def force(self, length: float, l0: float, rate: float = 0.0) -> float:
        """Tension [N] at ``length`` [m] (and lengthening rate ``rate`` [m/s]) for slack length ``l0`` [m]."""
        return law_force.py_func(self.law, self.law_parameters()[None, :], 0, float(length), float(rate), float(l0))[0]

    def energy(self, length: float, l0: float) -> float:
        """Strain energy [J] at ``length`` [m] for slack length ``l0`` [m]."""
        return law_energy.py_func(self.law, self.law_parameters()[None, :], 0, float(length), float(l0))


def law_values(element, law: LigamentLaw, references: bool = False) -> dict:
    """name -> value of ``element``'s parameters of ``law`` (or of its slack-length references)."""
    return {p.name: getattr(element, p.name) for p in (law.references if references else law.parameters)}


def check_law_values(element, field: str, law: LigamentLaw) -> None:
    """Check (and make floats of) ``element``'s law parameters and references against the
    declaration: each of the law's own within its bounds; a parameter of another law left at its
    default (else: "the LAW law has no NAME")."""
    own = by_name((*law.parameters, *law.references))
    for name, p in every_parameter().items():
        v = getattr(element, name)
        if name not in own:
            if v != p.default:
                raise InputError(f"{field}.{name}", f"the {law.key} law has no {name}.")
            continue
        q = own[name]
        if v is None and not q.required:
            continue
        object.__setattr__(element, name, q.check(v, f"{field}.{name}", f"{law.key} ligament"))

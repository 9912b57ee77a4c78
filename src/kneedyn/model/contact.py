"""Contact laws between two articular profiles (the registry of contact laws and their physics).

A contact pair joins profile ``i`` on body ``bi`` (the paper: the femoral profile, on the ground)
and profile ``j`` on body ``bj`` (the tibial profile, on the tibia). The paper's law is a rigid,
frictionless, bilateral constraint: the contact points coincide (eq. 7) and the tangents are
parallel (eq. 9-10); the contact force N acts along the normal of profile ``i`` and is the
constraint's multiplier. Its unknowns are (N, x_c, x'_c) and its equations three constraint
rows, written by :func:`add_rigid_contact` at the indices the assembly gives it.

A compliant law (``hertz``, ``hunt-crossley``) keeps the same unknowns with other meanings: (x_c, x'_c) are the
closest points of the two profiles (tangents parallel, and the separation d = r_j(x'_c) -
r_i(x_c) along the normal: d . (1, f1'(x_c)) = 0), the gap is g = d . n (> 0 apart, < 0
overlapping), and N is the law's force of the penetration delta = -g (and, for
``hunt-crossley`` and ``kelvin-voigt``, of its rate), written as the row N - F(delta, delta') = 0. N acts along n as in the rigid law (at the converged state d is parallel to n,
so applying N at either contact point gives the same moment). The rows are the rigid law's,
recombined (:func:`add_compliant_contact`).

The ``rigid-unilateral`` law is the rigid one while it pushes and, apart, the compliant rows with
no force; the stepper locates its lift-offs and impacts in time and applies
:func:`impact_impulse` (:mod:`kneedyn.solve.newmark`).

A new compliant law is a member of :class:`ContactLaw` in one family (:func:`is_elastic` or
:func:`is_damped`), its force function here (chosen by :func:`elastic_force` or
:func:`damped_force`), its energy in :func:`elastic_energy` and its parameters in
:data:`LAW_PARAMETERS` (docs/extending.md, recipe (b)).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .._jit import jit, jit_inner, jit_inner_py, jit_ir
from ..errors import InputError, check_number
from .params import Param, by_name, from_record, record, row
from .profiles import PolynomialProfile, poly_eval


class ContactLaw(IntEnum):
    """The contact laws (the registry)."""

    RIGID = 0  #: bilateral rigid frictionless contact (Moeinzadeh et al. 1983, eq. 7, 9-10, 16)
    HERTZ = 1  #: compliant, unilateral: N = K delta^e for a penetration delta > 0, else 0
    HUNT_CROSSLEY = 2  #: Hertz with Hunt & Crossley's damping: N = K delta^e (1 + 3/2 c delta'), >= 0
    LANKARANI_NIKRAVESH = 3  #: N = K delta^e (1 + chi delta'/delta'-), chi = 3 (1 - e^2) / 4
    FLORES = 4  #: N = K delta^e (1 + chi delta'/delta'-), chi = 8 (1 - e) / (5 e)
    ELASTIC_FOUNDATION = 5  #: a cartilage layer, p = M d / h, over the overlap of the osculating circles
    ELASTIC_FOUNDATION_LOG = 6  #: the same layer with p = -M ln(1 - d / h)
    RIGID_UNILATERAL = 7  #: the rigid constraint while it pushes (N >= 0); apart no force; impacts by Newton's law, restitution e
    KELVIN_VOIGT = 8  #: a linear spring-dashpot penalty: N = max(0, K delta + c delta') for delta > 0, else 0

    @property
    def key(self) -> str:
        return self.name.lower().replace("_", "-")

    @property
    def unknowns(self) -> int:
        """Algebraic unknowns the law adds to the system (contact force and contact abscissae)."""
        return 3

    @property
    def rate_dependent(self) -> bool:
        """The force depends on the rate of penetration (the Newton matrix needs dR/dq')."""
        return self in (ContactLaw.HUNT_CROSSLEY, ContactLaw.LANKARANI_NIKRAVESH, ContactLaw.FLORES, ContactLaw.KELVIN_VOIGT)

    @property
    def compliant(self) -> bool:
        """The bodies may separate and overlap: the force follows from the gap, not a constraint."""
        return self not in (ContactLaw.RIGID, ContactLaw.RIGID_UNILATERAL)

    @property
    def separates(self) -> bool:
        """The profiles may part (a gap to report): every law but the paper's bilateral one."""
        return self != ContactLaw.RIGID

    @property
    def dissipative(self) -> bool:
        """The contact can dissipate energy (a damped law, or impacts)."""
        return self.rate_dependent or self == ContactLaw.RIGID_UNILATERAL

    @property
    def parameters(self) -> tuple[Param, ...]:
        """The law's parameters, as :data:`LAW_PARAMETERS` declares them."""
        return LAW_PARAMETERS[self]

    @classmethod
    def from_key(cls, key: str) -> "ContactLaw":
        try:
            return cls[key.upper().replace("-", "_")]
        except KeyError:
            raise InputError("contact.law", f"unknown contact law {key!r}; known laws: {', '.join(m.key for m in cls)}.") from None


#: the slots of a pair's parameter row (``System.ct_par``, :meth:`TibiofemoralContact.params`), by law:
#: ``hertz`` and the damped laws (K [N/m^e], e, c [s/m], chi)
PAR_STIFFNESS, PAR_EXPONENT, PAR_DISSIPATION, PAR_CHI = 0, 1, 2, 3
#: ``kelvin-voigt``: K [N/m] at ``PAR_STIFFNESS``, its dashpot c [N s/m] here (and e = 1 at ``PAR_EXPONENT``, derived)
PAR_DAMPING = 2
#: ``rigid-unilateral`` (the restitution e)
PAR_RESTITUTION = 0
#: the elastic foundations (c0 = w M [N/m], the thickness h [m], the relative radius R [m])
PAR_C0, PAR_THICKNESS, PAR_RADIUS = 0, 1, 2
N_CONTACT_PARAMS = 4

# ---------------------------------------------------------------- the declaration, once per law
_STIFFNESS = Param("stiffness", "N/m^exponent", slot=PAR_STIFFNESS, lower=0.0, lower_open=True, symbol="K",
                   note_unit="unit", doc="K of N = K delta^e")
_EXPONENT = Param("exponent", "1", slot=PAR_EXPONENT, lower=1.0, default=1.5, quantity=False, doc="e of N = K delta^e (1.5: Hertz)")
#: the restitution laws' e: through chi (:func:`restitution_chi`) into ``PAR_CHI``
_IMPACT_E = Param("restitution", "1", lower=0.0, upper=1.0, lower_open=True, symbol="e",
                  doc="the coefficient of restitution of the impacts")
_LAYER = (
    Param("modulus", "Pa", lower=0.0, lower_open=True, record="modulus_Pa", symbol="E",
          doc="E of the cartilage layer (with poisson and width, c0 = w M at PAR_C0)"),
    Param("poisson", "1", lower=0.0, upper=0.5, upper_open=True, symbol="nu", doc="the layer's Poisson's ratio"),
    Param("thickness", "m", slot=PAR_THICKNESS, lower=0.0, lower_open=True, record="thickness_m", symbol="h",
          doc="the layer's thickness"),
    Param("width", "m", lower=0.0, lower_open=True, record="width_m", symbol="w", doc="the contact's out-of-plane width"),
)
#: every contact law's parameters: name, unit, bounds, default, slot in ``System.ct_par``, record
#: key. The checks, :meth:`TibiofemoralContact.params`, the model file's ``[contact]`` keys, the
#: result record and the sweep paths follow from it.
LAW_PARAMETERS: dict[ContactLaw, tuple[Param, ...]] = {
    ContactLaw.RIGID: (),
    ContactLaw.RIGID_UNILATERAL: (
        Param("restitution", "1", slot=PAR_RESTITUTION, lower=0.0, upper=1.0, symbol="e",
              doc="Newton's coefficient of restitution (0: plastic impacts, 1: elastic)"),),
    ContactLaw.HERTZ: (_STIFFNESS, _EXPONENT),
    ContactLaw.HUNT_CROSSLEY: (
        _STIFFNESS, _EXPONENT,
        Param("dissipation", "s/m", slot=PAR_DISSIPATION, lower=0.0, default=0.0, symbol="c", record="dissipation_s_per_m",
              doc="c of N = K delta^e (1 + 3/2 c delta') (OpenSim's HuntCrossleyForce convention)"),
        dataclasses.replace(_IMPACT_E, optional=True, doc="instead of the dissipation: c from e")),
    ContactLaw.LANKARANI_NIKRAVESH: (_STIFFNESS, _EXPONENT, _IMPACT_E),
    ContactLaw.FLORES: (_STIFFNESS, _EXPONENT, _IMPACT_E),
    ContactLaw.ELASTIC_FOUNDATION: _LAYER,
    ContactLaw.ELASTIC_FOUNDATION_LOG: _LAYER,
    ContactLaw.KELVIN_VOIGT: (
        Param("stiffness", "N/m", slot=PAR_STIFFNESS, lower=0.0, lower_open=True, symbol="K", note_unit="unit",
              doc="K of N = K delta + c delta'"),
        Param("damping", "N s/m", slot=PAR_DAMPING, lower=0.0, symbol="c", record="damping_N_s_per_m",
              doc="c of N = K delta + c delta' (the dashpot)"),
    ),
}


def every_parameter() -> dict[str, Param]:
    """Each parameter name any contact law declares (its first declaration)."""
    out: dict[str, Param] = {}
    for law in ContactLaw:
        for p in law.parameters:
            out.setdefault(p.name, p)
    return out


# The law families, by explicit membership (never by the order of the enum's values: a law added
# as 8 must not fall into another law's branch).
@jit_ir
def is_foundation(law):
    """An elastic-foundation layer (linear or log)."""
    return law == ContactLaw.ELASTIC_FOUNDATION or law == ContactLaw.ELASTIC_FOUNDATION_LOG


@jit_ir
def is_elastic(law):
    """A compliant law without damping: ``hertz`` or a foundation (:func:`elastic_force`)."""
    return law == ContactLaw.HERTZ or is_foundation(law)


@jit_ir
def is_damped(law):
    """A compliant law with damping: Hunt-Crossley and the restitution laws (:func:`damped_hertz_force`),
    Kelvin-Voigt (:func:`kelvin_voigt_force`); :func:`damped_force` chooses."""
    return (law == ContactLaw.HUNT_CROSSLEY or law == ContactLaw.LANKARANI_NIKRAVESH or law == ContactLaw.FLORES
            or law == ContactLaw.KELVIN_VOIGT)


@jit
def contact_pose(c, pf, nf, pt, nt, xc, xpc):
    """Pose (x0, y0, alpha) of body j that puts abscissa xc of profile i (on the ground) on
    abscissa xpc of profile j.

    Tangents parallel (eq. 9-10): alpha = pi + atan f1'(xc) - atan f2'(xpc); points coincident
    (eq. 7): r0 = rc - T(alpha) r'c.
    """
    f1, s1, _, _ = poly_eval(c, pf, nf, xc)
    f2, s2, _, _ = poly_eval(c, pt, nt, xpc)
    a = math.pi + math.atan(s1) - math.atan(s2)
    ca = math.cos(a)
    sa = math.sin(a)
    x0 = xc - (ca * xpc - sa * f2)
    y0 = f1 - (sa * xpc + ca * f2)
    return x0, y0, a


@jit
def femoral_normal(c, pf, nf, xc):
    """Unit outward normal of profile i (row ``pf`` of ``c``) at xc (toward body j) and its xc-derivative."""
    _, s1, k1, _ = poly_eval(c, pf, nf, xc)
    w = math.sqrt(1.0 + s1 * s1)
    w3 = w * w * w
    return -s1 / w, 1.0 / w, -k1 / w3, -k1 * s1 / w3


@jit_inner
def add_rigid_contact(c, pf, nf, pt, nt, bj, iz, z, cs, Q, R, K, with_tangent):
    """The rigid contact's force on body j (eq. 16) and its three constraint rows (eq. 7, 9).

    Profiles: rows ``pf`` (on the ground) and ``pt`` (on body ``bj``) of the coefficient table
    ``c``, with ``nf`` and ``nt`` coefficients. Unknowns at ``iz``: (N, x_c, x'_c); constraint
    rows R[iz:iz+3]. Q gets the generalized
    contact force N n(x_c) at r_c = (x_c, f1(x_c)) on body j (N > 0 pushes j away from i); K
    (the residual's tangent) gets -dQ/dz in the rows of body j and the constraint Jacobian in
    the contact's rows. Profile i is on the ground.
    """
    b = 3 * bj
    x0 = z[b]
    y0 = z[b + 1]
    nforce = z[iz]
    xc = z[iz + 1]
    xpc = z[iz + 2]
    f1, s1, k1, _ = poly_eval(c, pf, nf, xc)
    nx, ny, dnx, dny = femoral_normal(c, pf, nf, xc)
    ax = xc - x0
    ay = f1 - y0
    arm = ax * ny - ay * nx
    Q[b] += nforce * nx
    Q[b + 1] += nforce * ny
    Q[b + 2] += nforce * arm
    f2, s2, k2, _ = poly_eval(c, pt, nt, xpc)
    ca = cs[bj, 0]
    sa = cs[bj, 1]
    R[iz] = x0 + ca * xpc - sa * f2 - xc
    R[iz + 1] = y0 + sa * xpc + ca * f2 - f1
    R[iz + 2] = sa * (1.0 + s1 * s2) + ca * (s2 - s1)
    if not with_tangent:
        return
    K[b, iz] -= nx
    K[b + 1, iz] -= ny
    K[b + 2, iz] -= arm
    K[b, iz + 1] -= nforce * dnx
    K[b + 1, iz + 1] -= nforce * dny
    # d(arm)/dxc = (1, s1) x n + a x dn; (1, s1) x n = sqrt(1 + s1^2)
    K[b + 2, iz + 1] -= nforce * (math.sqrt(1.0 + s1 * s1) + ax * dny - ay * dnx)
    K[b + 2, b] -= -nforce * ny
    K[b + 2, b + 1] -= nforce * nx
    r = iz
    K[r, b] = 1.0
    K[r, b + 2] = -sa * xpc - ca * f2
    K[r, iz + 1] = -1.0
    K[r, iz + 2] = ca - sa * s2
    K[r + 1, b + 1] = 1.0
    K[r + 1, b + 2] = ca * xpc - sa * f2
    K[r + 1, iz + 1] = -s1
    K[r + 1, iz + 2] = sa + ca * s2
    K[r + 2, b + 2] = ca * (1.0 + s1 * s2) - sa * (s2 - s1)
    K[r + 2, iz + 1] = k1 * (sa * s2 - ca)
    K[r + 2, iz + 2] = k2 * (ca + sa * s1)


@jit_ir
def hertz_force(k, e, delta):
    """N = k delta^e for a penetration delta > 0 [m], else 0; and dN/d delta."""
    if delta <= 0.0:
        return 0.0, 0.0
    f = k * delta**e
    return f, e * f / delta


@jit_ir
def hertz_energy(k, e, delta):
    """The energy [J] stored at penetration delta: k delta^(e+1) / (e+1)."""
    if delta <= 0.0:
        return 0.0
    return k * delta ** (e + 1.0) / (e + 1.0)


@jit_inner_py  # also called from Python (through elastic_energy.py_func in the tests)
def foundation_force(law, c0, h, radius, delta):
    """N [N] and dN/d delta of an elastic-foundation layer (``docs/model.md``, *Elastic
    foundation*): thickness h [m], c0 = w M [N/m] (out-of-plane width times the layer's
    modulus M = E (1 - nu) / ((1 + nu) (1 - 2 nu))), the overlap of two circles of relative radius
    ``radius`` [m], d(s) = delta - s^2 / (2 R) over |s| < a = sqrt(2 R delta):

    - linear, p = M d / h: N = (4/3) (c0 / h) sqrt(2 R) delta^1.5;
    - log, p = -M ln(1 - d / h): N = 4 c0 (a - b atan(a / b)), b = sqrt(2 R (h - delta)),
      dN/d delta = 4 c0 R atan(a / b) / b; no value once delta >= h (NaN: the layer is crushed).
    """
    if delta <= 0.0:
        return 0.0, 0.0
    if law == ContactLaw.ELASTIC_FOUNDATION:
        return hertz_force(4.0 / 3.0 * c0 / h * math.sqrt(2.0 * radius), 1.5, delta)
    if delta >= h:
        return np.nan, np.nan
    a = math.sqrt(2.0 * radius * delta)
    b = math.sqrt(2.0 * radius * (h - delta))
    x = a / b
    t = math.atan(x)
    if x < 1e-2:  # a - b atan(a/b) = b (x^3/3 - x^5/5 + ...): the series, free of the difference's cancellation
        x2 = x * x
        rest = b * x * x2 * (1.0 / 3.0 - x2 * (1.0 / 5.0 - x2 * (1.0 / 7.0 - x2 / 9.0)))
    else:
        rest = a - b * t
    return 4.0 * c0 * rest, 4.0 * c0 * radius * t / b


@jit_inner
def elastic_force(law, p0, p1, p2, delta):
    """N and dN/d delta of an undamped compliant law: ``hertz`` (p0 = K, p1 = exponent) or an
    elastic foundation (p0 = c0, p1 = h, p2 = R; :func:`foundation_force`)."""
    if law == ContactLaw.HERTZ:
        return hertz_force(p0, p1, delta)
    return foundation_force(law, p0, p1, p2, delta)


@jit_inner
def elastic_energy(law, p0, p1, p2, delta):
    """The energy [J] an undamped law (or a damped law's spring) stores at penetration delta:
    hertz K delta^(e+1) / (e+1); the foundations' integral of N, by 12-point Gauss-Legendre in
    u = sqrt(delta'/delta), where N(delta u^2) is smooth."""
    if delta <= 0.0:
        return 0.0
    if law == ContactLaw.KELVIN_VOIGT:  # its linear spring
        return 0.5 * p0 * delta * delta
    if not is_foundation(law):  # hertz, or a damped law's spring
        return hertz_energy(p0, p1, delta)
    if law == ContactLaw.ELASTIC_FOUNDATION:
        return hertz_energy(4.0 / 3.0 * p0 / p1 * math.sqrt(2.0 * p2), 1.5, delta)
    u = 0.0
    for i in range(12):
        x = 0.5 * (_GL_X[i] + 1.0)
        u += 0.5 * _GL_W[i] * foundation_force(law, p0, p1, p2, delta * x * x)[0] * 2.0 * delta * x
    return u


_GL_X, _GL_W = (np.polynomial.legendre.leggauss(12)[0].copy(), np.polynomial.legendre.leggauss(12)[1].copy())


@jit_inner
def damped_hertz_force(k, e, beta, delta, rate):
    """N = k delta^e (1 + beta rate) for a penetration delta > 0 [m] at penetration rate
    ``rate`` [m/s], clipped at 0 (a contact never pulls); and dN/d delta, dN/d rate. beta [s/m]:
    3/2 c for ``hunt-crossley`` with OpenSim's dissipation c, chi / delta'- for the laws given a
    restitution (delta'- the approach rate at the start of the impact)."""
    if delta <= 0.0:
        return 0.0, 0.0, 0.0
    fe = k * delta**e
    g = 1.0 + beta * rate
    if g <= 0.0:
        return 0.0, 0.0, 0.0
    return fe * g, e * fe / delta * g, beta * fe


@jit_ir
def kelvin_voigt_force(k, c, delta, rate):
    """N = K delta + c delta' for a penetration delta > 0 [m] at penetration rate ``rate`` [m/s],
    clipped at 0 (a contact never pulls), else 0; and dN/d delta, dN/d rate. K [N/m], c [N s/m]."""
    if delta <= 0.0:
        return 0.0, 0.0, 0.0
    f = k * delta + c * rate
    if f <= 0.0:
        return 0.0, 0.0, 0.0
    return f, k, c


@jit_inner
def damped_force(law, k, e, c_h, chi, v_in, delta, rate):
    """N, dN/d delta and dN/d rate of a damped law (:func:`is_damped`), from its row's slots:
    ``kelvin-voigt`` (k = K, c_h = its c [N s/m]) or a damped Hertz law (k, e, c_h, chi and the
    impact memory v_in: :func:`restitution_beta`, :func:`damped_hertz_force`)."""
    if law == ContactLaw.KELVIN_VOIGT:
        return kelvin_voigt_force(k, c_h, delta, rate)
    return damped_hertz_force(k, e, restitution_beta(c_h, chi, v_in), delta, rate)


def restitution_chi(law: "ContactLaw", e: float) -> float:
    """The factor chi of a law given the coefficient of restitution e (Hunt & Crossley 1975;
    Lankarani & Nikravesh 1990; Flores et al. 2011)."""
    if law == ContactLaw.HUNT_CROSSLEY:
        return 1.5 * (1.0 - e)
    if law == ContactLaw.LANKARANI_NIKRAVESH:
        return 0.75 * (1.0 - e * e)
    return 8.0 * (1.0 - e) / (5.0 * e)


@jit_ir
def impact_impulse(e, approach, w):
    """Newton's impact law along the common normal: the impulse P [N s] that turns the approach
    rate ``approach`` = delta'- > 0 [m/s] into a rebound e delta'-, for a contact whose inverse
    effective mass is ``w`` = G M^-1 G^T [1/kg] (G: the gap's gradient in the body coordinates),
    and the kinetic energy [J] it dissipates, (1 - e^2) delta'-^2 / (2 w)."""
    return (1.0 + e) * approach / w, 0.5 * (1.0 - e * e) * approach * approach / w


#: a rigid-unilateral impact whose rebound e delta'- would be slower than this [m/s] ends in
#: contact (plastic): the bounces of a restitution e > 0 would otherwise never end (a Zeno sequence)
SETTLE_SPEED = 1e-3


#: an impact slower than this [m/s] is a persistent contact, elastic: the restitution laws'
#: damping chi delta'/delta'- grows without bound as the approach rate delta'- goes to zero
IMPACT_SPEED_MIN = 1e-3


@jit_ir
def restitution_beta(c_h, chi, v_in):
    """beta [s/m] of :func:`damped_hertz_force`: 3/2 c with a dissipation c (chi = 0), chi / v_in
    for a restitution law after an impact at v_in >= :data:`IMPACT_SPEED_MIN`, else 0 (a contact
    resting since the start, or touching down more slowly, is elastic until its next impact)."""
    if chi == 0.0:
        return 1.5 * c_h
    return chi / v_in if v_in >= IMPACT_SPEED_MIN else 0.0


@jit_inner
def add_compliant_contact(c, pf, nf, pt, nt, bj, iz, z, v, cs, Q, R, K, C, law, k_h, e_h, c_h, chi, v_in, with_tangent):
    """A compliant contact (module docstring): the rigid law's force and rows, with its two
    compatibility rows (d_x, d_y) recombined into the closest-point row d_x + f1' d_y and the
    force row N - F(delta, delta'), delta = -(n . d). The penetration rate is the normal
    approach of the body's material point at the contact, delta' = -(n . v0 + omega (a x n))
    (the contact points' sliding is tangential). C (n x nq) gets dR/dq' of the force row. ``chi``
    > 0: a restitution law, with ``v_in`` the approach rate at the impact's start (the pair's
    memory, :func:`kneedyn.model.assembly.update_contact_memory`)."""
    add_rigid_contact(c, pf, nf, pt, nt, bj, iz, z, cs, Q, R, K, with_tangent)
    b = 3 * bj
    xc = z[iz + 1]
    f1, s1, k1, _ = poly_eval(c, pf, nf, xc)
    nx, ny, dnx, dny = femoral_normal(c, pf, nf, xc)
    dx = R[iz]
    dy = R[iz + 1]
    delta = -(nx * dx + ny * dy)
    ax = xc - z[b]
    ay = f1 - z[b + 1]
    arm, rate = _arm_and_rate(nx, ny, ax, ay, v[b], v[b + 1], v[b + 2])
    if is_elastic(law):  # undamped; c_h: a foundation's R
        f, df = elastic_force(law, k_h, e_h, c_h, delta)
        dfv = 0.0
    else:
        f, df, dfv = damped_force(law, k_h, e_h, c_h, chi, v_in, delta, rate)
    R[iz] = dx + s1 * dy
    R[iz + 1] = z[iz] - f
    if not with_tangent:
        return delta
    for j in range(z.shape[0]):
        kx = K[iz, j]
        ky = K[iz + 1, j]
        K[iz, j] = kx + s1 * ky
        K[iz + 1, j] = df * (nx * kx + ny * ky)
    K[iz, iz + 1] += k1 * dy
    K[iz + 1, iz + 1] += df * (dx * dnx + dy * dny)
    K[iz + 1, iz] += 1.0
    if dfv != 0.0:
        # -dF/d rate * d rate/dz: through a = r_c - r0 (x0, y0) and n, a (x_c); d rate/dx0 = w ny,
        # d rate/dy0 = -w nx, d rate/dx_c = -(n' . v0 + w d(a x n)/dx_c)
        w = v[b + 2]
        darm = math.sqrt(1.0 + s1 * s1) + ax * dny - ay * dnx
        K[iz + 1, b] -= dfv * (w * ny)
        K[iz + 1, b + 1] -= dfv * (-w * nx)
        K[iz + 1, iz + 1] -= dfv * (-(dnx * v[b] + dny * v[b + 1] + w * darm))
        # dR/dq' = -dF/d rate * d rate/dq' = dfv (n, a x n)
        C[iz + 1, b] += dfv * nx
        C[iz + 1, b + 1] += dfv * ny
        C[iz + 1, b + 2] += dfv * arm
    return delta


@jit_ir
def _arm_and_rate(nx, ny, ax, ay, vx, vy, w):
    """The moment arm a x n of the contact force about the body's centre (a = r_c - r0) and the
    penetration rate delta' = -(n . v0 + w (a x n)) of the body's material point at r_c."""
    arm = ax * ny - ay * nx
    return arm, -(nx * vx + ny * vy + w * arm)


@jit_inner_py
def contact_rate(c, pf, nf, x0, y0, vx, vy, w, xc):
    """The penetration rate delta' [m/s] of a pair (see :func:`add_compliant_contact`)."""
    f1, _, _, _ = poly_eval(c, pf, nf, xc)
    nx, ny, _, _ = femoral_normal(c, pf, nf, xc)
    return _arm_and_rate(nx, ny, xc - x0, f1 - y0, vx, vy, w)[1]


@jit
def contact_gap(c, pf, nf, pt, nt, x0, y0, a, xc, xpc):
    """The gap g = n . (r_j(x'_c) - r_i(x_c)) [m] of a pair at a pose: > 0 apart, < 0 overlapping."""
    f1, _, _, _ = poly_eval(c, pf, nf, xc)
    f2, _, _, _ = poly_eval(c, pt, nt, xpc)
    nx, ny, _, _ = femoral_normal(c, pf, nf, xc)
    ca = math.cos(a)
    sa = math.sin(a)
    return nx * (x0 + ca * xpc - sa * f2 - xc) + ny * (y0 + sa * xpc + ca * f2 - f1)


def relative_radius(f1: PolynomialProfile, x1: float, f2: PolynomialProfile, x2: float) -> float:
    """R [m] with 1/R = kappa_1 + kappa_2, each profile's convexity toward the other at its
    contact abscissa, kappa = -f'' / (1 + f'^2)^1.5 (both bodies lie below their profiles)."""
    kappa = 0.0
    for f, x in ((f1, x1), (f2, x2)):
        _, s1, k1 = f.evaluate(x)
        kappa += -k1 / (1.0 + s1 * s1) ** 1.5
    return 1.0 / kappa if kappa > 0.0 else math.inf


@dataclass(frozen=True)
class TibiofemoralContact:
    """The knee's contact law and its parameters: ``rigid`` (the paper's), ``rigid-unilateral``
    (rigid while it pushes, with impacts of ``restitution`` e), ``hertz`` with
    ``stiffness`` K [N/m^e] and ``exponent`` e (>= 1; 1.5 by default, Hertz's point contact), or
    ``hunt-crossley``, Hertz with ``dissipation`` c [s/m]; the restitution laws and the elastic
    foundations. Which parameters a law takes, their units, bounds, defaults and row slots are
    declared once, in :data:`LAW_PARAMETERS`; the checks, :meth:`params`, :meth:`describe` and
    :meth:`from_record` read that declaration."""

    law: ContactLaw = ContactLaw.RIGID
    stiffness: float | None = None
    exponent: float | None = None  #: e of the Hertz-type laws (None: 1.5)
    dissipation: float = 0.0  #: c [s/m] of ``hunt-crossley`` (OpenSim's HuntCrossleyForce convention)
    restitution: float | None = None  #: e of the restitution laws (and of ``hunt-crossley`` instead of c)
    modulus: float | None = None  #: E [Pa] of an elastic-foundation layer
    poisson: float | None = None  #: its Poisson's ratio nu [1], 0 <= nu < 0.5
    thickness: float | None = None  #: its thickness h [m]
    width: float | None = None  #: the contact's out-of-plane width w [m]
    damping: float | None = None  #: c [N s/m] of ``kelvin-voigt``'s dashpot

    #: the parameters each law takes (names; the declaration is :data:`LAW_PARAMETERS`); any other
    #: one given is refused (it would be ignored)
    PARAMETERS = {law: tuple(p.name for p in ps) for law, ps in LAW_PARAMETERS.items()}

    @property
    def foundation(self) -> bool:
        return self.law in (ContactLaw.ELASTIC_FOUNDATION, ContactLaw.ELASTIC_FOUNDATION_LOG)

    def values(self) -> dict[str, float | None]:
        """name -> value of the law's declared parameters."""
        return {p.name: getattr(self, p.name) for p in self.law.parameters}

    def __post_init__(self) -> None:
        law = self.law
        if isinstance(law, str):
            law = ContactLaw.from_key(law)
        elif isinstance(law, bool) or not isinstance(law, (int, ContactLaw)) or law not in set(ContactLaw):
            raise InputError("contact.law", f"expected a contact law ({', '.join(m.key for m in ContactLaw)}), got {law!r}.")
        law = ContactLaw(law)
        object.__setattr__(self, "law", law)
        every = every_parameter()
        for k, p in every.items():
            check_number(getattr(self, k), f"contact.{k}", optional=True)
        takes = by_name(law.parameters)
        for k, p in every.items():  # a value given to a law without that parameter (a zero dissipation is the default)
            v = getattr(self, k)
            if v is not None and k not in takes and not (v == 0.0 and p.default == 0.0):
                raise InputError(f"contact.{k}", f"a {law.key} contact has no {k} (it would be ignored); its "
                                 f"parameters are {', '.join(takes) if takes else 'none'}.")
        known = {p.name: p.default if getattr(self, p.name) is None else getattr(self, p.name) for p in law.parameters}
        for p in law.parameters:  # (a law without an exponent keeps None: replace() keeps it so)
            v = known[p.name]
            if v is None and not p.required:
                continue
            object.__setattr__(self, p.name, p.check(v, f"contact.{p.name}", f"{law.key} contact", known))
        if law == ContactLaw.HUNT_CROSSLEY and self.dissipation != 0.0 and self.restitution is not None:
            raise InputError("contact.restitution", "give hunt-crossley a dissipation or a restitution, not both.")

    @classmethod
    def from_record(cls, d: dict) -> "TibiofemoralContact":
        """The contact of a result file's record (the inverse of :meth:`describe`); a key its law
        does not declare is refused (it would be dropped silently)."""
        law = ContactLaw.from_key(d["law"])
        known = {"law", *(k for p in law.parameters for k in (p.record_key, p.name, f"{p.name}_unit"))}
        for k in d:
            if k not in known:
                raise InputError(f"contact.{k}", f"a {law.key} contact's record has no {k!r}; its keys are "
                                 f"{', '.join(sorted(known))}.")
        return cls(law, **from_record(law.parameters, d))

    @property
    def layer_modulus(self) -> float:
        """M = E (1 - nu) / ((1 + nu) (1 - 2 nu)) [Pa], the layer's confined modulus."""
        nu = self.poisson
        return self.modulus * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu))

    def params(self, radius: float | None = None) -> tuple[float, ...]:
        """The law's parameter row: each declared parameter at its slot, and the values derived
        from them (a foundation's c0 and the pair's relative radius R [m], :func:`relative_radius`
        of its profiles at the starting contact; a restitution law's chi)."""
        if self.law == ContactLaw.RIGID:
            return ()
        out = row(self.law.parameters, self.values(), N_CONTACT_PARAMS)
        if self.foundation:
            if radius is None or not (math.isfinite(radius) and radius > 0.0):
                raise InputError("contact", f"an elastic foundation needs profiles that are convex toward each other at "
                                 f"the start (relative radius > 0), got {radius}.")
            out[PAR_C0] = self.width * self.layer_modulus
            out[PAR_RADIUS] = float(radius)
        elif self.law == ContactLaw.KELVIN_VOIGT:
            out[PAR_EXPONENT] = 1.0  # its spring is K delta^1 (the stored energy and the damping power read it)
        elif self.law.rate_dependent:
            out[PAR_CHI] = 0.0 if self.restitution is None else restitution_chi(self.law, self.restitution)
        return tuple(out)

    def describe(self) -> dict:
        """The record of a result file: the law and its parameters (keys from the declaration)."""
        return {"law": self.law.key, **record(self.law.parameters, self.values())}

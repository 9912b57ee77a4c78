"""The assembled knee: tibia body, articular profiles, ligaments, starting contact.

Frames and signs (data sheet, "Frames and signs"): the femur frame (x, y) is fixed, +x anterior;
the femur occupies y < f1(x). The tibia frame (x', y') has its origin at the tibial centre of
mass, y' along the tibial axis toward the knee; the tibia occupies y' < f2(x'). A tibial point is
r = r0 + T(alpha) r' with r0 = (x0, y0); flexion = alpha - 180 deg.

The compiled functions below are the model's physics, written once: the contact conditions
(eq. 7 and 9-10) with their Jacobian, and the generalized forces on the tibia (ligaments eq.
12-15, contact eq. 16, external load eq. 18) with their derivatives. Solvers compose them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from .._jit import jit

from ..errors import InputError
from .ligaments import Ligament, attachment_geometry, law_energy, law_force
from .profiles import PolynomialProfile, poly_derivs

# ---------------------------------------------------------------- compiled physics


@jit
def contact_pose(cf, ct, xc, xpc):
    """Tibial pose (x0, y0, alpha) that puts femoral abscissa xc on tibial abscissa xpc.

    Tangents parallel (eq. 9-10): alpha = pi + atan f1'(xc) - atan f2'(xpc); points coincident
    (eq. 7): r0 = rc - T(alpha) r'c.
    """
    f1, s1, _, _ = poly_derivs(cf, xc)
    f2, s2, _, _ = poly_derivs(ct, xpc)
    a = math.pi + math.atan(s1) - math.atan(s2)
    ca = math.cos(a)
    sa = math.sin(a)
    x0 = xc - (ca * xpc - sa * f2)
    y0 = f1 - (sa * xpc + ca * f2)
    return x0, y0, a


@jit
def contact_constraints(cf, ct, x0, y0, a, xc, xpc, r, jac):
    """Contact residuals r (3) and their Jacobian jac (3 x 5) in (x0, y0, alpha, xc, xpc).

    r[0:2] = r0 + T(alpha) r'c - rc (eq. 7); r[2] = t1 x T(alpha) t2 (eq. 9), t = (1, f').
    """
    f1, s1, k1, _ = poly_derivs(cf, xc)
    f2, s2, k2, _ = poly_derivs(ct, xpc)
    ca = math.cos(a)
    sa = math.sin(a)
    r[0] = x0 + ca * xpc - sa * f2 - xc
    r[1] = y0 + sa * xpc + ca * f2 - f1
    r[2] = sa * (1.0 + s1 * s2) + ca * (s2 - s1)
    for i in range(3):
        for j in range(5):
            jac[i, j] = 0.0
    jac[0, 0] = 1.0
    jac[0, 2] = -sa * xpc - ca * f2
    jac[0, 3] = -1.0
    jac[0, 4] = ca - sa * s2
    jac[1, 1] = 1.0
    jac[1, 2] = ca * xpc - sa * f2
    jac[1, 3] = -s1
    jac[1, 4] = sa + ca * s2
    jac[2, 2] = ca * (1.0 + s1 * s2) - sa * (s2 - s1)
    jac[2, 3] = k1 * (sa * s2 - ca)
    jac[2, 4] = k2 * (ca + sa * s1)


@jit
def femoral_normal(cf, xc):
    """Unit outward normal of the femur at xc (toward the tibia) and its xc-derivative."""
    _, s1, k1, _ = poly_derivs(cf, xc)
    w = math.sqrt(1.0 + s1 * s1)
    w3 = w * w * w
    return -s1 / w, 1.0 / w, -k1 / w3, -k1 * s1 / w3


@jit
def add_contact_load(cf, x0, y0, xc, nforce, q, dq):
    """Add the contact force N n(xc) at rc = (xc, f1(xc)) (eq. 16) to q; derivatives to dq.

    dq columns: (x0, y0, alpha, N, xc). N > 0 pushes the tibia away from the femur.
    """
    f1, s1, _, _ = poly_derivs(cf, xc)
    nx, ny, dnx, dny = femoral_normal(cf, xc)
    ax = xc - x0
    ay = f1 - y0
    arm = ax * ny - ay * nx
    q[0] += nforce * nx
    q[1] += nforce * ny
    q[2] += nforce * arm
    dq[0, 3] += nx
    dq[1, 3] += ny
    dq[2, 3] += arm
    dq[0, 4] += nforce * dnx
    dq[1, 4] += nforce * dny
    # d(arm)/dxc = (1, s1) x n + a x dn; (1, s1) x n = sqrt(1 + s1^2)
    dq[2, 4] += nforce * (math.sqrt(1.0 + s1 * s1) + ax * dny - ay * dnx)
    dq[2, 0] += -nforce * ny
    dq[2, 1] += nforce * nx


@jit
def add_ligament_loads(law, par, tib, fem, l0, x0, y0, a, q, dq, force, length):
    """Add every ligament's pull (eq. 13-15) to q and its (x0, y0, alpha) derivatives to dq.

    Writes each ligament's tension [N] into ``force`` and length [m] into ``length``.
    """
    ca = math.cos(a)
    sa = math.sin(a)
    for m in range(law.shape[0]):
        rx, ry, dx, dy, L = attachment_geometry(tib[m], fem[m], x0, y0, ca, sa)
        F, dF = law_force(law[m], par[m], L, l0[m])
        force[m] = F
        length[m] = L
        if F == 0.0 and dF == 0.0:
            continue
        ux = dx / L
        uy = dy / L
        fx = F * ux
        fy = F * uy
        q[0] += fx
        q[1] += fy
        q[2] += rx * fy - ry * fx
        # S = dF u u^T + F/L (I - u u^T); dd/dx0 = (-1, 0), dd/dy0 = (0, -1), dd/da = (ry, -rx)
        g = F / L
        sxx = dF * ux * ux + g * (1.0 - ux * ux)
        syy = dF * uy * uy + g * (1.0 - uy * uy)
        sxy = (dF - g) * ux * uy
        for j in range(3):
            if j == 0:
                ddx, ddy = -1.0, 0.0
            elif j == 1:
                ddx, ddy = 0.0, -1.0
            else:
                ddx, ddy = ry, -rx
            dfx = sxx * ddx + sxy * ddy
            dfy = sxy * ddx + syy * ddy
            dq[0, j] += dfx
            dq[1, j] += dfy
            dmz = rx * dfy - ry * dfx
            if j == 2:  # d rho / d alpha = (-ry, rx)
                dmz += -ry * fy - rx * fx
            dq[2, j] += dmz


@jit
def ligament_state(law, par, tib, fem, l0, x0, y0, a, force, length):
    """Each ligament's tension [N] and length [m] at a pose, without the derivatives."""
    ca = math.cos(a)
    sa = math.sin(a)
    for m in range(law.shape[0]):
        L = attachment_geometry(tib[m], fem[m], x0, y0, ca, sa)[4]
        force[m] = law_force(law[m], par[m], L, l0[m])[0]
        length[m] = L


@jit
def add_external_load(fext, mext, a, q, dq):
    """Force fext [N] along -x' through the centre of mass, moment mext [N m]; + extends."""
    ca = math.cos(a)
    sa = math.sin(a)
    q[0] += -fext * ca
    q[1] += -fext * sa
    q[2] += -mext
    dq[0, 2] += fext * sa
    dq[1, 2] += -fext * ca


@jit
def tibia_loads(cf, law, par, tib, fem, l0, x0, y0, a, nforce, xc, fext, mext, q, dq, force, length):
    """Resultant force and moment on the tibia q = (Fx, Fy, Mz) [N, N, N m] and dq (3 x 5)."""
    for i in range(3):
        q[i] = 0.0
        for j in range(5):
            dq[i, j] = 0.0
    add_ligament_loads(law, par, tib, fem, l0, x0, y0, a, q, dq, force, length)
    add_contact_load(cf, x0, y0, xc, nforce, q, dq)
    add_external_load(fext, mext, a, q, dq)


@jit
def strain_energy(law, par, length, l0):
    """Total ligament strain energy [J] for lengths ``length`` [m]."""
    u = 0.0
    for m in range(law.shape[0]):
        u += law_energy(law[m], par[m], length[m], l0[m])
    return u


# ---------------------------------------------------------------- plain data


def tibia_to_femur(x0: float, y0: float, alpha: float, points: np.ndarray) -> np.ndarray:
    """Tibia-frame points (n, 2) [m] in the femur frame: r = r0 + T(alpha) r' (eq. 4)."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    p = np.asarray(points, dtype=float)
    return np.c_[x0 + ca * p[:, 0] - sa * p[:, 1], y0 + sa * p[:, 0] + ca * p[:, 1]]


class ModelArrays(NamedTuple):
    """The model packed as arrays for the compiled solvers (SI units)."""

    cf: np.ndarray
    ct: np.ndarray
    dom_f: np.ndarray
    dom_t: np.ndarray
    inertia: np.ndarray  # (M, M, I)
    law: np.ndarray
    par: np.ndarray
    tib: np.ndarray
    fem: np.ndarray
    l0: np.ndarray


@dataclass(frozen=True)
class Tibia:
    """Rigid tibia: mass [kg] and moment of inertia about its centre of mass [kg m^2]."""

    mass: float
    inertia: float

    def __post_init__(self) -> None:
        for name in ("mass", "inertia"):
            v = float(getattr(self, name))
            object.__setattr__(self, name, v)
            if not (math.isfinite(v) and v > 0.0):
                raise InputError(f"tibia.{name}", f"{name} must be a positive number, got {v}.")


@dataclass(frozen=True)
class StartContact:
    """Starting contact abscissae: femoral x_c [m] and tibial x'_c [m] (paper: -4.2 cm, 2.5 cm)."""

    femur_x: float
    tibia_x: float

    def __post_init__(self) -> None:
        for name in ("femur_x", "tibia_x"):
            v = float(getattr(self, name))
            object.__setattr__(self, name, v)
            if not math.isfinite(v):
                raise InputError(f"start.{name}", f"the starting contact abscissa must be a finite number, got {v}.")


@dataclass(frozen=True)
class KneeModel:
    """The two-dimensional knee of Moeinzadeh et al. (1983), as plain frozen data.

    Change it with :meth:`replace` (or :func:`dataclasses.replace`); a changed model is a new
    object and the original is never touched. ``provenance`` maps dotted field paths to
    ``{"status", "source"}`` and does not take part in comparisons.
    """

    name: str
    tibia: Tibia
    femur_profile: PolynomialProfile
    tibia_profile: PolynomialProfile
    ligaments: tuple[Ligament, ...]
    start: StartContact
    provenance: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)
    citation: str = field(default="", compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "ligaments", tuple(self.ligaments))
        names = [lig.name for lig in self.ligaments]
        if len(set(names)) != len(names):
            raise InputError("ligaments", f"ligament names must be unique, got {names}.")
        self._check_start()

    def replace(self, **changes: Any) -> "KneeModel":
        """A copy with ``changes`` applied (see :func:`dataclasses.replace`)."""
        return dataclasses.replace(self, **changes)

    def ligament(self, name: str) -> Ligament:
        for lig in self.ligaments:
            if lig.name == name:
                return lig
        raise InputError(f"ligaments.{name}", f"the model has no ligament {name!r} (it has {[l.name for l in self.ligaments]}).")

    # -- geometry ----------------------------------------------------------
    def _check_start(self) -> None:
        xc, xpc = self.start.femur_x, self.start.tibia_x
        if not self.femur_profile.contains(xc):
            raise InputError("start.femur_x", f"x_c = {xc} m lies outside the femoral profile's domain {list(self.femur_profile.domain)}.")
        if not self.tibia_profile.contains(xpc):
            raise InputError("start.tibia_x", f"x'_c = {xpc} m lies outside the tibial profile's domain {list(self.tibia_profile.domain)}.")
        # Local non-penetration: the femur (below its profile) must be curved more tightly
        # than the tibial surface it sits on; kappa_f < 0 convex femur, kappa_t the tibial one.
        kf = self.femur_profile.curvature(xc)
        kt = self.tibia_profile.curvature(xpc)
        if kf + kt >= 0.0:
            raise InputError(
                "start",
                f"the profiles cannot touch at x_c = {xc} m, x'_c = {xpc} m: the surfaces would "
                f"interpenetrate there (femoral curvature {kf:.4g} 1/m, tibial {kt:.4g} 1/m).",
            )

    def start_pose(self) -> tuple[float, float, float]:
        """(x0 [m], y0 [m], alpha [rad]) at the starting contact."""
        return contact_pose(self.femur_profile.array, self.tibia_profile.array, self.start.femur_x, self.start.tibia_x)

    def ligament_lengths(self, x0: float, y0: float, alpha: float) -> np.ndarray:
        """Current length [m] of each ligament at pose (x0 [m], y0 [m], alpha [rad])."""
        ca, sa = math.cos(alpha), math.sin(alpha)
        return np.array([attachment_geometry(np.asarray(l.tibia), np.asarray(l.femur), x0, y0, ca, sa)[4] for l in self.ligaments])

    def slack_lengths(self) -> np.ndarray:
        """l0 [m] of each ligament: start length / (1 + prestrain)."""
        start = self.ligament_lengths(*self.start_pose())
        e0 = np.array([l.prestrain for l in self.ligaments])
        return start / (1.0 + e0)

    def arrays(self) -> ModelArrays:
        n = len(self.ligaments)
        return ModelArrays(
            cf=self.femur_profile.array,
            ct=self.tibia_profile.array,
            dom_f=np.asarray(self.femur_profile.domain),
            dom_t=np.asarray(self.tibia_profile.domain),
            inertia=np.array([self.tibia.mass, self.tibia.mass, self.tibia.inertia]),
            law=np.array([int(l.law) for l in self.ligaments], dtype=np.int64),
            par=np.array([l.law_parameters() for l in self.ligaments]).reshape(n, -1) if n else np.zeros((0, 4)),
            tib=np.array([l.tibia for l in self.ligaments]).reshape(n, 2),
            fem=np.array([l.femur for l in self.ligaments]).reshape(n, 2),
            l0=self.slack_lengths() if n else np.zeros(0),
        )

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "KneeModel":
        """The model recorded in a result file's metadata (the inverse of :meth:`to_dict`)."""
        from .ligaments import LigamentLaw

        try:
            ligs = tuple(
                Ligament(name=n, stiffness=v["stiffness_N_per_m2"], tibia=tuple(v["tibia_m"]), femur=tuple(v["femur_m"]),
                         prestrain=v["prestrain"], law=LigamentLaw[v["law"].upper()])
                for n, v in d["ligaments"].items()
            )
            return cls(
                name=d["name"],
                tibia=Tibia(d["tibia"]["mass_kg"], d["tibia"]["inertia_kg_m2"]),
                femur_profile=PolynomialProfile(tuple(d["femur_profile"]["coefficients"]), tuple(d["femur_profile"]["domain_m"])),
                tibia_profile=PolynomialProfile(tuple(d["tibia_profile"]["coefficients"]), tuple(d["tibia_profile"]["domain_m"])),
                ligaments=ligs,
                start=StartContact(d["start"]["femur_x_m"], d["start"]["tibia_x_m"]),
                provenance=d.get("provenance", {}),
            )
        except (KeyError, TypeError) as exc:
            raise InputError("model", f"the recorded model is incomplete (missing {exc}).") from None

    def to_dict(self) -> dict[str, Any]:
        """Every model parameter in SI units (what result files record)."""
        return {
            "name": self.name,
            "tibia": {"mass_kg": self.tibia.mass, "inertia_kg_m2": self.tibia.inertia},
            "femur_profile": {"coefficients": list(self.femur_profile.coefficients), "domain_m": list(self.femur_profile.domain)},
            "tibia_profile": {"coefficients": list(self.tibia_profile.coefficients), "domain_m": list(self.tibia_profile.domain)},
            "ligaments": {
                l.name: {"law": l.law.name.lower(), "stiffness_N_per_m2": l.stiffness, "tibia_m": list(l.tibia),
                         "femur_m": list(l.femur), "prestrain": l.prestrain}
                for l in self.ligaments
            },
            "start": {"femur_x_m": self.start.femur_x, "tibia_x_m": self.start.tibia_x},
            "provenance": self.provenance,
        }


@jit
def external_work(fe, me, pose, step_work):
    """Cumulative work [J] of the external load along a pose history (n, 3).

    Trapezoidal in the load, dW = (Q_n + Q_n+1)/2 . (q_n+1 - q_n) with Q the generalized load
    of :func:`add_external_load`, except where ``step_work`` holds the work of a step the solver
    split at a load jump (NaN elsewhere).
    """
    n = pose.shape[0]
    w = np.zeros(n)
    q0 = np.zeros(3)
    q1 = np.zeros(3)
    dq = np.zeros((3, 5))
    add_external_load(fe[0], me[0], pose[0, 2], q0, dq)
    for k in range(1, n):
        for i in range(3):
            q1[i] = 0.0
        add_external_load(fe[k], me[k], pose[k, 2], q1, dq)
        dw = 0.0
        for i in range(3):
            dw += 0.5 * (q0[i] + q1[i]) * (pose[k, i] - pose[k - 1, i])
            q0[i] = q1[i]
        w[k] = w[k - 1] + (dw if np.isnan(step_work[k]) else step_work[k])
    return w


@jit
def strain_energy_history(law, par, lengths, l0):
    """Ligament strain energy [J] for each row of ``lengths`` (n, n_lig)."""
    out = np.zeros(lengths.shape[0])
    for k in range(lengths.shape[0]):
        out[k] = strain_energy(law, par, lengths[k], l0)
    return out

"""The patella: a second moving body, its tendon to the tibia and the quadriceps that pulls it.

Frames (docs/preset-patella.md):

- The **trochlea** (the femoral groove the patella slides on) faces anteriorly, which the femur
  frame's y = f(x) cannot describe, so its profile g(u) is written in a frame of its own fixed in
  the femur: origin ``trochlea_frame[:2]`` [m] and angle ``trochlea_frame[2]`` [rad] in the femur
  frame; the femur lies below the profile there (w < g(u)), as it does below f1.
- The **patella** frame (x'', y'') has its origin at the patella's centre of mass, y'' toward its
  articular surface (posterior); the patella lies below its profile, y'' < f3(x''). Its pose in
  the femur frame is (x_p, y_p, theta_p); with the contact aligned, theta_p = phi + pi at the
  contact's start, and +x'' points distally.
- The **patellar tendon** runs from a point of the patella (the distal pole) to a point of the
  tibia (the tuberosity), with any ligament law; its slack length follows from a reference
  strain or force at the start, as a ligament's does.
- The **quadriceps** is a line force: its magnitude pulls a patella point (the proximal pole)
  toward a femur-fixed point (its line of action), with any load history. The run gives the
  history (``KneeModel.quadriceps(history)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .contact import ContactLaw, TibiofemoralContact, contact_pose
from .ligaments import Ligament, LigamentLaw, every_parameter
from .loads import BodyLoad, BodyLoadKind, Load
from .profiles import PolynomialProfile

PATELLA = 1  #: the patella's body index (the tibia is 0)


def _finite_pair(path: str, v) -> tuple[float, float]:
    p = tuple(float(x) for x in v)
    if len(p) != 2 or not all(math.isfinite(x) for x in p):
        raise InputError(path, f"expected two finite numbers of metres, got {list(v)}.")
    return p  # type: ignore[return-value]


@dataclass(frozen=True)
class Tendon:
    """The patellar tendon: from ``patella`` (x'', y'') [m] to ``tibia`` (x', y') [m].

    ``law``, ``stiffness`` (the law's own unit: N/m^2 for ``quadratic``, N per unit strain for
    ``blankevoort1991``), ``transition_strain``, ``damping`` [N s], and one of ``prestrain``
    (the reference strain at the start), ``reference_force`` [N] or ``slack_length`` [m], as a
    :class:`~kneedyn.model.ligaments.Ligament` has them."""

    stiffness: float
    patella: tuple[float, float]
    tibia: tuple[float, float]
    law: LigamentLaw = LigamentLaw.BLANKEVOORT1991
    prestrain: float = 0.0
    transition_strain: float = Ligament.transition_strain  # (the ligament's defaults, from the declaration)
    damping: float = Ligament.damping
    reference_force: float | None = None
    slack_length: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "patella", _finite_pair("patella.tendon.patella", self.patella))
        object.__setattr__(self, "tibia", _finite_pair("patella.tendon.tibia", self.tibia))
        object.__setattr__(self, "law", LigamentLaw(self.law))
        self.ligament()  # validates the law's parameters

    def ligament(self) -> Ligament:
        """The tendon as a two-point element of the ligament laws (name ``PT``)."""
        try:
            return Ligament("PT", tibia=self.tibia, femur=self.patella, law=self.law,
                            **{name: getattr(self, name) for name in every_parameter()})
        except InputError as exc:
            raise InputError(exc.field.replace("ligaments.PT", "patella.tendon"), str(exc).split(": ", 1)[1]) from None

    def describe(self) -> dict:
        """The record of a result file: the ligament's record (:meth:`Ligament.record`) with the
        tendon's two points."""
        rec = self.ligament().record()
        del rec["tibia_m"], rec["femur_m"]
        return {**rec, "patella_m": list(self.patella), "tibia_m": list(self.tibia)}

    @classmethod
    def from_dict(cls, d: dict) -> "Tendon":
        lig = Ligament.from_record("PT", {**d, "femur_m": d["patella_m"]})
        return cls(patella=lig.femur, tibia=lig.tibia, law=lig.law, **{name: getattr(lig, name) for name in every_parameter()})


@dataclass(frozen=True)
class Patella:
    """The patella and what acts on it, as plain frozen data (SI units, module docstring).

    mass [kg], inertia about its centre of mass [kg m^2]; ``profile`` f3(x'') its articular
    surface in its own frame; ``trochlea`` g(u) the femoral groove in the frame
    ``trochlea_frame`` = (x [m], y [m], angle [rad]) of the femur; ``start`` = (u_c, x''_c) [m]
    the contact abscissae at the start (they set the patella's starting pose); ``tendon``;
    ``quadriceps_patella`` (x'', y'') [m] where the quadriceps pulls and ``quadriceps_femur``
    (x, y) [m] the femur-fixed point it pulls toward; ``contact`` the patellofemoral law (any
    law of :class:`~kneedyn.model.contact.ContactLaw`; rigid by default)."""

    mass: float
    inertia: float
    profile: PolynomialProfile
    trochlea: PolynomialProfile
    trochlea_frame: tuple[float, float, float]
    start: tuple[float, float]
    tendon: Tendon
    quadriceps_patella: tuple[float, float]
    quadriceps_femur: tuple[float, float]
    contact: TibiofemoralContact = field(default_factory=TibiofemoralContact)

    def __post_init__(self) -> None:
        for name in ("mass", "inertia"):
            v = float(getattr(self, name))
            object.__setattr__(self, name, v)
            if not (math.isfinite(v) and v > 0.0):
                raise InputError(f"patella.{name}", f"{name} must be a positive number, got {v}.")
        fr = tuple(float(v) for v in self.trochlea_frame)
        if len(fr) != 3 or not all(math.isfinite(v) for v in fr):
            raise InputError("patella.trochlea_frame", f"the trochlea's frame is (x [m], y [m], angle), three finite numbers; "
                             f"got {list(self.trochlea_frame)}.")
        object.__setattr__(self, "trochlea_frame", fr)
        object.__setattr__(self, "start", _finite_pair("patella.start", self.start))
        object.__setattr__(self, "quadriceps_patella", _finite_pair("patella.quadriceps.patella", self.quadriceps_patella))
        object.__setattr__(self, "quadriceps_femur", _finite_pair("patella.quadriceps.femur", self.quadriceps_femur))
        u, xp = self.start
        if not self.trochlea.contains(u):
            raise InputError("patella.start.trochlea_u", f"u_c = {u} m lies outside the trochlea's domain {list(self.trochlea.domain)}.")
        if not self.profile.contains(xp):
            raise InputError("patella.start.patella_x", f"x''_c = {xp} m lies outside the patellar profile's domain "
                             f"{list(self.profile.domain)}.")
        kf, kp = self.trochlea.curvature(u), self.profile.curvature(xp)
        if kf + kp >= 0.0:
            raise InputError("patella.start", f"the trochlea and the patella cannot touch at u_c = {u} m, x''_c = {xp} m: the "
                             f"surfaces would interpenetrate there (curvatures {kf:.4g} and {kp:.4g} 1/m).")

    def start_pose(self) -> tuple[float, float, float]:
        """(x_p, y_p [m], theta_p [rad]) of the patella in the femur frame at the start."""
        cg, cp = self.trochlea.coefficients, self.profile.coefficients
        c = np.zeros((2, max(len(cg), len(cp))))
        c[0, : len(cg)] = cg
        c[1, : len(cp)] = cp
        x, y, a = contact_pose(c, 0, len(cg), 1, len(cp), *self.start)
        ox, oy, phi = self.trochlea_frame
        co, si = math.cos(phi), math.sin(phi)
        return ox + co * x - si * y, oy + si * x + co * y, a + phi

    def quadriceps(self, history: Load, name: str = "F_quad") -> BodyLoad:
        """The quadriceps with magnitude ``history`` [N] (a line force on the patella; a muscle
        pulls, so a negative magnitude is refused)."""
        from .loads import LoadShape

        low = float(history.table()[1].min()) if history.kind == LoadShape.TABLE and history.table()[1].size else (
            float(history.params()[0]) if history.kind != LoadShape.NONE else 0.0)
        if low < 0.0:
            raise InputError("quadriceps", f"the quadriceps can only pull: its magnitude must be >= 0 N, got {low:g} N.")
        return BodyLoad(name, history, BodyLoadKind.LINE, PATELLA, point=self.quadriceps_patella, femur=self.quadriceps_femur)

    def describe(self) -> dict:
        return {
            "mass_kg": self.mass, "inertia_kg_m2": self.inertia,
            "profile": {"coefficients": list(self.profile.coefficients), "domain_m": list(self.profile.domain)},
            "trochlea": {"coefficients": list(self.trochlea.coefficients), "domain_m": list(self.trochlea.domain),
                         "frame": {"origin_m": list(self.trochlea_frame[:2]), "angle_deg": math.degrees(self.trochlea_frame[2])}},
            "start": {"trochlea_u_m": self.start[0], "patella_x_m": self.start[1]},
            "tendon": self.tendon.describe(),
            "quadriceps": {"patella_m": list(self.quadriceps_patella), "femur_m": list(self.quadriceps_femur)},
            **({"contact": self.contact.describe()} if self.contact.law != ContactLaw.RIGID else {}),
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Patella":
        fr = d["trochlea"]["frame"]
        return cls(
            d["mass_kg"], d["inertia_kg_m2"],
            PolynomialProfile(tuple(d["profile"]["coefficients"]), tuple(d["profile"]["domain_m"])),
            PolynomialProfile(tuple(d["trochlea"]["coefficients"]), tuple(d["trochlea"]["domain_m"])),
            (*fr["origin_m"], math.radians(fr["angle_deg"])),
            (d["start"]["trochlea_u_m"], d["start"]["patella_x_m"]),
            Tendon.from_dict(d["tendon"]),
            tuple(d["quadriceps"]["patella_m"]), tuple(d["quadriceps"]["femur_m"]),
            TibiofemoralContact.from_record(d.get("contact", {"law": "rigid"})),
        )


# ---------------------------------------------------------------- derived outputs

#: the derived columns of a model with a patella: name -> unit
PATELLA_COLUMNS = {"PT_angle": "deg", "PT_moment_arm": "m", "PT_quad_ratio": "1", "quad_moment_arm": "m"}
#: the scalar outputs of a model with a patella (its tendon is a force element, ``peak_F_PT``): name -> unit
PATELLA_OUTPUTS: dict[str, str] = {"peak_N_pf": "N", "t_peak_N_pf": "s", "peak_F_quad": "N"}


def quadriceps_loads(el) -> list[int]:
    """The loads of ``el`` that are a quadriceps: line forces on the patella."""
    return [k for k, ld in enumerate(el.loads) if ld.body == PATELLA and ld.kind == BodyLoadKind.LINE]


@dataclass(frozen=True)
class PatellaOutputs:
    """What a knee with a patella adds to a run's outputs (:attr:`kneedyn.model.assembly.Elements.outputs`):
    the columns of :func:`patella_outputs`, and the peak of the patellofemoral pair's force (and
    its time) and of the quadriceps force. ``tendon``: the patellar tendon's force element;
    ``pair_force``: the patellofemoral pair's force column."""

    tendon: str = "PT"
    pair_force: str = "N_pf"
    columns = PATELLA_COLUMNS

    def table(self, el, cols: dict) -> dict:
        return patella_outputs(el, cols, self.tendon)

    def peaks(self, el) -> dict[str, str]:
        quads = quadriceps_loads(el)
        return {"peak_N_pf": self.pair_force, **({"peak_F_quad": el.loads[quads[0]].name} if quads else {})}

    def peak_times(self, el) -> dict[str, str]:
        return {"t_peak_N_pf": self.pair_force}


def _world(x, y, a, p):
    """Body points ``p`` (2,) in the femur frame for poses (x, y, a) (arrays)."""
    ca, sa = np.cos(a), np.sin(a)
    return x + ca * p[0] - sa * p[1], y + sa * p[0] + ca * p[1]


def patella_outputs(el, cols: dict, tendon: str = "PT") -> dict:
    """The quantities clinicians and modellers quote, from a result's columns (SI, angles of the
    table in degrees):

    - ``PT_angle`` [deg]: the patellar tendon's angle to the tibial axis (y'), positive when the
      tendon runs anteriorly from the tuberosity (the usual sagittal-plane convention);
    - ``PT_moment_arm`` [m]: the tendon line's distance from the tibiofemoral contact point,
      positive when its pull extends the knee;
    - ``PT_quad_ratio`` [1]: patellar tendon force / quadriceps force (NaN while the quadriceps
      pulls less than 1 N);
    - ``quad_moment_arm`` [m]: the effective quadriceps moment arm, the extending moment of the
      tendon about the contact point per newton of quadriceps force.
    """
    pt = next(f for f in el.forces if f.name == tendon)
    quads = quadriceps_loads(el)
    a_t = np.radians(cols["alpha"])
    a_p = np.radians(cols["theta_p"])
    tx, ty = _world(cols["x0"], cols["y0"], a_t, pt.point_b)  # the tuberosity
    px, py = _world(cols["xp"], cols["yp"], a_p, pt.point_a)  # the patella's apex
    ux, uy = px - tx, py - ty
    length = np.hypot(ux, uy)
    ux, uy = ux / length, uy / length
    # the tendon's direction in the tibia frame: anterior is -x'
    ax = np.cos(a_t) * ux + np.sin(a_t) * uy
    ay = -np.sin(a_t) * ux + np.cos(a_t) * uy
    out = {"PT_angle": np.degrees(np.arctan2(-ax, ay))}
    femur = el.profiles[0].profile
    cx = np.asarray(cols["xc"])
    cy = np.polynomial.polynomial.polyval(cx, np.asarray(femur.coefficients))
    # the moment of a unit pull along u at the tuberosity about the contact point: (r - c) x u;
    # extending is a negative rotation (flexion = alpha - 180 deg falls)
    arm = -((tx - cx) * uy - (ty - cy) * ux)
    out["PT_moment_arm"] = arm
    fq = np.sum([np.asarray(cols[el.loads[k].name]) for k in quads], axis=0) if quads else np.zeros_like(arm)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(fq > 1.0, np.asarray(cols[f"F_{tendon}"]) / fq, np.nan)
    out["PT_quad_ratio"] = ratio
    out["quad_moment_arm"] = ratio * arm
    return out

"""The knee of Moeinzadeh et al. (1983) as plain data, and the elements it assembles into.

Frames and signs (data sheet, "Frames and signs"): the femur frame (x, y) is fixed, +x anterior;
the femur occupies y < f1(x). The tibia frame (x', y') has its origin at the tibial centre of
mass, y' along the tibial axis toward the knee; the tibia occupies y' < f2(x'). A tibial point is
r = r0 + T(alpha) r' with r0 = (x0, y0); flexion = alpha - 180 deg.

:meth:`KneeModel.elements` turns the knee into the element tables of
:mod:`kneedyn.model.assembly`: one moving body (the tibia), two profiles (the femoral one on the
ground), one rigid contact pair, one two-point element per ligament, and the body loads it is
given. The physics lives in the element rooms (:mod:`.ligaments`, :mod:`.contact`,
:mod:`.loads`) and is assembled by :func:`kneedyn.model.assembly.assemble`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..errors import InputError
from .assembly import AttachedProfile, Body, ContactPair, Elements, ForceElement, GROUND, System, build_system
from .contact import ContactLaw, TibiofemoralContact, contact_pose, relative_radius
from .ligaments import Ligament, two_point_geometry
from .loads import BodyLoad, Load
from .patella import PATELLA, Patella, PatellaOutputs
from .profiles import PolynomialProfile

# ---------------------------------------------------------------- plain data


def tibia_to_femur(x0: float, y0: float, alpha: float, points: np.ndarray) -> np.ndarray:
    """Tibia-frame points (n, 2) [m] in the femur frame: r = r0 + T(alpha) r' (eq. 4)."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    p = np.asarray(points, dtype=float)
    return np.c_[x0 + ca * p[:, 0] - sa * p[:, 1], y0 + sa * p[:, 0] + ca * p[:, 1]]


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
    gravity: tuple[float, float] = (0.0, 0.0)
    loads: tuple[BodyLoad, ...] = ()
    contact: TibiofemoralContact = TibiofemoralContact()
    patella: Patella | None = None
    recommended_dt: float | None = None  #: a preset's time step [s] (``[solver] dt``): simulate's default for this model
    #: a preset's integrator (``[solver] integrator``: "newmark" or "generalized-alpha"): simulate's default for this model
    recommended_integrator: str | None = None
    recommended_rho_inf: float | None = None  #: with generalized-alpha: the preset's ``[solver] rho_inf`` (0 to 1)
    provenance: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)
    citation: str = field(default="", compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "ligaments", tuple(self.ligaments))
        g = tuple(float(v) for v in self.gravity)
        if len(g) != 2 or not all(math.isfinite(v) for v in g):
            raise InputError("gravity.acceleration", f"gravity must be two finite numbers [gx, gy] in m/s^2, got {list(self.gravity)}.")
        object.__setattr__(self, "gravity", g)
        object.__setattr__(self, "loads", tuple(self.loads))
        for ld in self.loads:
            if not isinstance(ld, BodyLoad):
                raise InputError("loads", f"expected kneedyn.BodyLoad entries, got {type(ld).__name__}.")
        names = [lig.name for lig in self.ligaments]
        if len(set(names)) != len(names):
            raise InputError("ligaments", f"ligament names must be unique, got {names}.")
        for lig in self.ligaments:
            if lig.bundle in names:
                raise InputError(f"ligaments.{lig.name}.bundle", f"bundle {lig.bundle!r} is also a ligament's name; the "
                                 f"columns F_<name> and F_<bundle> would collide.")
        if self.recommended_dt is not None:
            object.__setattr__(self, "recommended_dt", float(self.recommended_dt))
            if not (math.isfinite(self.recommended_dt) and self.recommended_dt > 0.0):
                raise InputError("solver.dt", f"the time step must be a finite number > 0 s, got {self.recommended_dt}.")
        self._check_integrator()
        for k, ld in enumerate(self.loads):
            if ld.body == PATELLA and self.patella is None:
                raise InputError(f"loads.{k}.body", f"load {ld.name!r} acts on the patella, and the model has none.")
            if ld.body not in (0, PATELLA):
                raise InputError(f"loads.{k}.body", f"load {ld.name!r} acts on body {ld.body}; the bodies are 0 (tibia) "
                                 f"and 1 (patella).")
        self._check_start()

    def replace(self, **changes: Any) -> "KneeModel":
        """A copy with ``changes`` applied (see :func:`dataclasses.replace`)."""
        known = {f.name for f in dataclasses.fields(self)}
        for key in changes:
            if key not in known:
                raise InputError(key, f"a KneeModel has no field {key!r}; its fields are {', '.join(sorted(known))}.")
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
        cf, ct = self.femur_profile.coefficients, self.tibia_profile.coefficients
        c = np.zeros((2, max(len(cf), len(ct))))
        c[0, : len(cf)] = cf
        c[1, : len(ct)] = ct
        return contact_pose(c, 0, len(cf), 1, len(ct), self.start.femur_x, self.start.tibia_x)

    def ligament_lengths(self, x0: float, y0: float, alpha: float) -> np.ndarray:
        """Current length [m] of each ligament at pose (x0 [m], y0 [m], alpha [rad])."""
        q = np.array([x0, y0, alpha], dtype=np.float64)
        cs = np.array([[math.cos(alpha), math.sin(alpha)]])
        return np.array([two_point_geometry(q, q, cs, 0, *l.tibia, GROUND, *l.femur, False)[6] for l in self.ligaments])

    def slack_lengths(self) -> np.ndarray:
        """l0 [m] of each ligament: from its reference strain, reference force or given slack length."""
        start = self.ligament_lengths(*self.start_pose())
        return np.array([l.slack_from_start(float(L)) for l, L in zip(self.ligaments, start)])

    def elements(self, loads: Sequence[BodyLoad] = ()) -> Elements:
        """The knee as element tables for the assembly, driven by ``loads`` and the model's own.

        With a patella: a second body (``xp``, ``yp``, ``theta_p``), the trochlea (on the femur,
        in its own frame) and the patellar profile, the patellofemoral pair (``N_pf``,
        ``uc_pf``, ``xpc_pf``) and the tendon ``PT`` from the patella to the tibia."""
        x0, y0, alpha = self.start_pose()
        l0 = self.slack_lengths() if self.ligaments else np.zeros(0)
        bodies = (Body("tibia", self.tibia.mass, self.tibia.inertia, (x0, y0, alpha), ("x0", "y0", "alpha"),
                       ("vx0", "vy0", "flexion_rate"), flexion=True),)
        profiles = (AttachedProfile("femur", GROUND, self.femur_profile), AttachedProfile("tibia", 0, self.tibia_profile))
        radius = (relative_radius(self.femur_profile, self.start.femur_x, self.tibia_profile, self.start.tibia_x)
                  if self.contact.foundation else None)
        contacts = (ContactPair("tibiofemoral", self.contact.law, (0, 1), (self.start.femur_x, self.start.tibia_x),
                                ("N", "xc", "xpc"), self.contact.params(radius)),)
        forces = tuple(ForceElement(l.name, l.law, tuple(l.law_parameters()), 0, l.tibia, GROUND, l.femur, float(l0[k]),
                                    l.bundle) for k, l in enumerate(self.ligaments))
        p = self.patella
        if p is not None:
            bodies += (Body("patella", p.mass, p.inertia, p.start_pose(), ("xp", "yp", "theta_p"), ("vxp", "vyp", "omega_p")),)
            profiles += (AttachedProfile("trochlea", GROUND, p.trochlea, p.trochlea_frame),
                         AttachedProfile("patella", PATELLA, p.profile))
            radius = relative_radius(p.trochlea, p.start[0], p.profile, p.start[1]) if p.contact.foundation else None
            contacts += (ContactPair("patellofemoral", p.contact.law, (2, 3), p.start, ("N_pf", "uc_pf", "xpc_pf"),
                                     p.contact.params(radius)),)
            tendon = p.tendon.ligament()
            forces += (ForceElement("PT", tendon.law, tuple(tendon.law_parameters()), PATELLA, p.tendon.patella, 0,
                                    p.tendon.tibia, self.tendon_slack_length()),)
        return Elements(bodies=bodies, profiles=profiles, contacts=contacts, forces=forces, loads=tuple(loads) + self.loads,
                        gravity=self.gravity, outputs=(PatellaOutputs(),) if p is not None else ())

    def tendon_length(self, tibia_pose, patella_pose) -> float:
        """The patellar tendon's length [m] at these poses (x, y [m], angle [rad]) of tibia and patella."""
        p = self.patella
        if p is None:
            raise InputError("patella", "the model has no patella.")
        q = np.array([*tibia_pose, *patella_pose], dtype=np.float64)
        cs = np.array([[math.cos(q[2]), math.sin(q[2])], [math.cos(q[5]), math.sin(q[5])]])
        return float(two_point_geometry(q, q, cs, PATELLA, *p.tendon.patella, 0, *p.tendon.tibia, False)[6])

    def tendon_slack_length(self) -> float:
        """l0 [m] of the patellar tendon, from its reference strain, force or given slack length."""
        return self.patella.tendon.ligament().slack_from_start(self.tendon_length(self.start_pose(), self.patella.start_pose()))

    def quadriceps(self, history: Load) -> BodyLoad:
        """The quadriceps force with magnitude ``history`` [N] (column ``F_quad``)."""
        if self.patella is None:
            raise InputError("quadriceps", f"the model {self.name!r} has no patella, so no quadriceps to drive; use a preset "
                             f"with one (knee-with-patella).")
        return self.patella.quadriceps(history)

    def system(self, loads: Sequence[BodyLoad] = ()) -> System:
        """The compiled structure of :meth:`elements`."""
        return build_system(self.elements(loads))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "KneeModel":
        """The model recorded in a result file's metadata (the inverse of :meth:`to_dict`)."""

        try:
            ligs = tuple(Ligament.from_record(n, v) for n, v in d["ligaments"].items())
            return cls(
                name=d["name"],
                tibia=Tibia(d["tibia"]["mass_kg"], d["tibia"]["inertia_kg_m2"]),
                femur_profile=PolynomialProfile(tuple(d["femur_profile"]["coefficients"]), tuple(d["femur_profile"]["domain_m"])),
                tibia_profile=PolynomialProfile(tuple(d["tibia_profile"]["coefficients"]), tuple(d["tibia_profile"]["domain_m"])),
                ligaments=ligs,
                start=StartContact(d["start"]["femur_x_m"], d["start"]["tibia_x_m"]),
                gravity=tuple(d.get("gravity_m_per_s2", (0.0, 0.0))),
                contact=TibiofemoralContact.from_record(d.get("contact", {"law": "rigid"})),
                patella=Patella.from_dict(d["patella"]) if "patella" in d else None,
                recommended_dt=d.get("recommended_dt_s"),
                recommended_integrator=d.get("recommended_integrator"),
                recommended_rho_inf=d.get("recommended_rho_inf"),
                provenance=d.get("provenance", {}),
            )
        except (KeyError, TypeError) as exc:
            raise InputError("model", f"the recorded model is incomplete (missing {exc}).") from None

    def _check_integrator(self) -> None:
        from ..solve.integrators import check_integrator

        rho = check_integrator(self.recommended_integrator, self.recommended_rho_inf, prefix="solver.", recommendation=True)
        object.__setattr__(self, "recommended_rho_inf", rho)

    def to_dict(self) -> dict[str, Any]:
        """Every model parameter in SI units (what result files record)."""
        return {
            "name": self.name,
            "tibia": {"mass_kg": self.tibia.mass, "inertia_kg_m2": self.tibia.inertia},
            "femur_profile": {"coefficients": list(self.femur_profile.coefficients), "domain_m": list(self.femur_profile.domain)},
            "tibia_profile": {"coefficients": list(self.tibia_profile.coefficients), "domain_m": list(self.tibia_profile.domain)},
            "ligaments": {l.name: l.record() for l in self.ligaments},
            "start": {"femur_x_m": self.start.femur_x, "tibia_x_m": self.start.tibia_x},
            "gravity_m_per_s2": list(self.gravity),
            "loads": {ld.name: ld.describe() for ld in self.loads},
            **({"contact": self.contact.describe()} if self.contact.law != ContactLaw.RIGID else {}),
            **({"patella": self.patella.describe()} if self.patella is not None else {}),
            **({"recommended_dt_s": self.recommended_dt} if self.recommended_dt is not None else {}),
            **({"recommended_integrator": self.recommended_integrator} if self.recommended_integrator else {}),
            **({"recommended_rho_inf": self.recommended_rho_inf} if self.recommended_rho_inf is not None else {}),
            "provenance": self.provenance,
        }

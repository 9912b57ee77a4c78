"""Presets: TOML model files with the provenance of every value.

A model file has the sections ``[meta]``, ``[tibia]``, ``[femur_profile]``,
``[tibia_profile]``, ``[start]``, one ``[ligaments.<NAME>]`` table per ligament or fibre (any
number; the keys depend on its ``law``, see :data:`LAW_KEYS`), optionally ``[gravity]
acceleration = [gx, gy]`` (m/s^2, femur frame) and ``[[loads]]`` entries (``kind = "force" |
"moment" | "line"``, ``shape = "rect" | "expsine" | "table"``, ...), which a separate loads file
(:func:`load_loads`) may hold too.
Each value is either a bare number/array in SI units or a table
``{ value = ..., unit = "...", status = "transcribed|reading|reconstructed|assumed|user",
source = "..." }``; a ``unit``, when given, must be the SI unit the field expects. Unknown keys
are errors.
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, ValidationError, conlist, create_model, model_validator

from ..errors import InputError, input_error_from
from ..tables import read_toml
from ..model.contact import ContactLaw, TibiofemoralContact, every_parameter as contact_parameters
from ..model.knee import KneeModel, StartContact, Tibia
from ..model.ligaments import TENDON_REFERENCES, Ligament, LigamentLaw
from ..model.params import Param
from ..model.patella import PATELLA, Patella, Tendon
from ..model.loads import SHAPES, BodyLoad, BodyLoadKind, LoadShape, TabulatedLoad, pulse
from ..model.profiles import PolynomialProfile

StatusWord = Literal["transcribed", "reading", "reconstructed", "assumed", "user"]


class _Quantity(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    unit: str | None = None
    status: StatusWord | None = None
    source: str | None = None

    @model_validator(mode="before")
    @classmethod
    def _wrap_bare(cls, data: Any) -> Any:
        return data if isinstance(data, dict) else {"value": data}


class QFloat(_Quantity):
    value: float


class QPair(_Quantity):
    value: conlist(float, min_length=2, max_length=2)


class QList(_Quantity):
    value: conlist(float, min_length=1)


class QStr(_Quantity):
    value: str


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


class MetaSpec(_Section):
    name: str
    title: str = ""
    citation: str = ""


class TibiaSpec(_Section):
    mass: QFloat
    inertia: QFloat


class ProfileSpec(_Section):
    """Either ``coefficients`` (+ ``domain``) or ``points``: a CSV of digitized (x, y), fitted at
    load time by :func:`kneedyn.fit.fit_profile` (the domain defaults to the points' x range)."""

    coefficients: QList | None = None
    points: QStr | None = None
    point_unit: Literal["m", "cm", "mm"] = "m"
    confidence: float = 0.95
    max_degree: int = 8
    domain: QPair | None = None

    @model_validator(mode="after")
    def _one_source(self) -> "ProfileSpec":
        if (self.coefficients is None) == (self.points is None):
            raise ValueError("give either coefficients or points (a CSV of digitized x, y), not both or neither")
        if self.coefficients is not None and self.domain is None:
            raise ValueError("a profile given by coefficients needs its domain [x_min, x_max] in m")
        return self


class StartSpec(_Section):
    femur_x: QFloat
    tibia_x: QFloat


def _law_keys(law: LigamentLaw) -> dict[str, Param]:
    """file key -> parameter of a ``law`` ligament (its law's parameters and its slack-length references)."""
    return {p.file_key: p for p in (*law.parameters, *law.references)}


def _optional_floats(keys, bare: tuple[str, ...] = ()) -> dict[str, Any]:
    return {k: ((float if k in bare else QFloat) | None, None) for k in keys}


#: the keys a ligament table may hold, per law (from the laws' declarations; validated per law,
#: the field named in the error)
LAW_KEYS: dict[str, tuple[str, ...]] = {law.key: ("tibia", "femur", *_law_keys(law), "bundle") for law in LigamentLaw}
#: every law's parameter keys (the schema; which of them a law takes is checked per law)
_LIGAMENT_KEYS = tuple(dict.fromkeys(k for law in LigamentLaw for k in _law_keys(law)))
def _tendon_keys(law: LigamentLaw) -> dict[str, Param]:
    """file key -> parameter of a ``law`` tendon (its table names the strain as TENDON_REFERENCES do)."""
    return {p.file_key: p for p in (*law.parameters, *TENDON_REFERENCES)}


_TENDON_KEYS = tuple(dict.fromkeys(k for law in LigamentLaw for k in _tendon_keys(law)))
#: a key every law needs (its value has no default) is a required field of the schema
_REQUIRED = tuple(k for k in _LIGAMENT_KEYS if all(k in _law_keys(law) and _law_keys(law)[k].required for law in LigamentLaw))


class LigamentSpec(create_model("_LigamentKeys", __base__=_Section, **{k: (QFloat, ...) for k in _REQUIRED},  # type: ignore[misc]
                                **_optional_floats(k for k in _LIGAMENT_KEYS if k not in _REQUIRED))):
    law: Literal[tuple(LAW_KEYS)] = LigamentLaw.QUADRATIC.key  # type: ignore[valid-type]
    tibia: QPair
    femur: QPair
    bundle: str | None = None

    @model_validator(mode="after")
    def _keys_of_the_law(self) -> "LigamentSpec":
        allowed = LAW_KEYS[self.law]
        for key in (*_LIGAMENT_KEYS, "bundle"):
            if getattr(self, key) is not None and key not in allowed:
                raise ValueError(f"{key} is not a key of the {self.law} law (its keys: {', '.join(allowed)})")
        refs = LigamentLaw.from_key(self.law).references
        given = [p.file_key for p in refs if getattr(self, p.file_key) is not None]
        if len(given) > 1:
            raise ValueError(f"give one of {', '.join(given)}: each sets the slack length")
        return self


class GravitySpec(_Section):
    acceleration: QPair


class ContactSpec(create_model("_ContactKeys", __base__=_Section,  # type: ignore[misc]
                               **_optional_floats((p.file_key for p in contact_parameters().values()),
                                                  tuple(p.file_key for p in contact_parameters().values() if not p.quantity)))):
    """``[contact]``: the tibiofemoral contact law (``rigid``, the paper's, by default) and the
    parameters its declaration (:data:`kneedyn.model.contact.LAW_PARAMETERS`) names."""

    law: Literal[tuple(m.key for m in ContactLaw)] = ContactLaw.RIGID.key  # type: ignore[valid-type]


class TrochleaSpec(ProfileSpec):
    """``[patella.trochlea]``: the femoral groove's profile in its own frame (origin [m] and
    angle [deg] in the femur frame)."""

    frame_origin: QPair
    frame_angle: QFloat


class PatellaStartSpec(_Section):
    trochlea_u: QFloat
    patella_x: QFloat


class TendonSpec(create_model("_TendonKeys", __base__=_Section, **{k: (QFloat, ...) for k in _REQUIRED},  # type: ignore[misc]
                              **_optional_floats(k for k in _TENDON_KEYS if k not in _REQUIRED))):
    law: Literal[tuple(LAW_KEYS)] = LigamentLaw.BLANKEVOORT1991.key  # type: ignore[valid-type]
    patella: QPair
    tibia: QPair


class QuadricepsSpec(_Section):
    patella: QPair
    femur: QPair


class PatellaSpec(_Section):
    """``[patella]``: a second moving body (docs/preset-patella.md)."""

    mass: QFloat
    inertia: QFloat
    profile: ProfileSpec
    trochlea: TrochleaSpec
    start: PatellaStartSpec
    tendon: TendonSpec
    quadriceps: QuadricepsSpec
    contact: ContactSpec | None = None


class SolverSpec(_Section):
    """``[solver]``: the time step and the integrator the model needs (simulate's defaults for it)."""

    dt: QFloat | None = None
    integrator: Literal["newmark", "generalized-alpha"] | None = None
    rho_inf: QFloat | None = None


class LoadSpec(_Section):
    """One ``[[loads]]`` entry: a time history applied to the tibia."""

    name: str | None = None
    body: Literal["tibia", "patella"] = "tibia"
    kind: Literal[tuple(k.name.lower() for k in BodyLoadKind)] = BodyLoadKind.FORCE.name.lower()  # type: ignore[valid-type]
    shape: Literal[tuple(k for k in SHAPES if k != LoadShape.NONE.key)] = LoadShape.RECT.key  # type: ignore[valid-type]
    amplitude: QFloat | None = None
    duration: QFloat | None = None
    start: QFloat | None = None
    decay: float = 4.73
    file: QStr | None = None
    outside: Literal["zero", "hold"] | None = None
    direction: QPair | None = None
    point: QPair | None = None
    tibia: QPair | None = None
    femur: QPair | None = None

    @model_validator(mode="after")
    def _keys_of_the_kind(self) -> "LoadSpec":
        allowed = BodyLoadKind[self.kind.upper()].keys
        for key in dict.fromkeys(k for kind in BodyLoadKind for k in kind.keys):
            if getattr(self, key) is not None and key not in allowed:
                raise ValueError(f"{key} is not a key of a {self.kind} load")
        if self.kind == "line" and ((self.tibia is None) == (self.point is None) or self.femur is None):
            raise ValueError("a line load needs the body point (tibia = [x', y'], or point = [x, y] on the patella) and "
                             "femur = [x, y] (m)")
        if self.shape == LoadShape.TABLE.key:
            if self.file is None or self.amplitude is not None or self.duration is not None:
                raise ValueError("a table load gives file = \"...\" (time [s], value rows) and no amplitude or duration")
        elif self.amplitude is None or self.duration is None or self.file is not None or self.outside is not None:
            raise ValueError(f"a {self.shape} load needs amplitude and duration (and no file or outside)")
        return self


class ModelSpec(_Section):
    meta: MetaSpec
    tibia: TibiaSpec
    femur_profile: ProfileSpec
    tibia_profile: ProfileSpec
    start: StartSpec
    ligaments: dict[str, LigamentSpec]
    gravity: GravitySpec | None = None
    contact: ContactSpec | None = None
    patella: PatellaSpec | None = None
    solver: SolverSpec | None = None
    loads: list[LoadSpec] = []


class LoadsFileSpec(_Section):
    """A separate loads file: ``[[loads]]`` entries only."""

    loads: list[LoadSpec]


#: the SI unit each quantity must be given in (a law's parameters: the unit of its declaration)
UNITS: dict[str, str | None] = {
    "tibia.mass": "kg", "tibia.inertia": "kg m^2",
    "femur_profile.coefficients": "m^(1-k)", "femur_profile.domain": "m", "femur_profile.points": None,
    "tibia_profile.coefficients": "m^(1-k)", "tibia_profile.domain": "m", "tibia_profile.points": None,
    "start.femur_x": "m", "start.tibia_x": "m", "gravity.acceleration": "m/s^2",
    "tibia": "m", "femur": "m",
    "load.amplitude.force": "N", "load.amplitude.line": "N", "load.amplitude.moment": "N m", "load.duration": "s",
    "patella.mass": "kg", "patella.inertia": "kg m^2", "patella": "m",
    "patella.profile.coefficients": "m^(1-k)", "patella.profile.domain": "m", "patella.profile.points": None,
    "patella.trochlea.coefficients": "m^(1-k)", "patella.trochlea.domain": "m", "patella.trochlea.points": None,
    "patella.trochlea.frame_origin": "m", "patella.trochlea.frame_angle": "deg",
    "patella.start.trochlea_u": "m", "patella.start.patella_x": "m", "quadriceps.patella": "m", "quadriceps.femur": "m",
    "solver.dt": "s", "solver.rho_inf": "1", "load.start": "s", "load.direction": "1", "load.point": "m", "load.tibia": "m", "load.femur": "m", "load.file": None,
}


def available_presets() -> list[str]:
    return sorted(p.name[:-5] for p in resources.files(__package__).iterdir() if p.name.endswith(".toml"))


def preset_path(name: str) -> Path:
    res = resources.files(__package__) / f"{name}.toml"
    if not res.is_file():
        raise InputError("preset", f"unknown preset {name!r}; available presets: {', '.join(available_presets())}.")
    return Path(str(res))


def load_preset(name: str) -> KneeModel:
    """The model of a shipped preset, e.g. ``load_preset("moeinzadeh1983")``."""
    return load_model(preset_path(name))


def load_model(path: str | Path) -> KneeModel:
    """Read and validate a model file in the preset format."""
    return model_from_dict(read_toml(path, "model"), source=str(path))


def _check_unit(path: str, key: str, q: _Quantity, want: str | None = None) -> None:
    """``q``'s unit against ``UNITS[key]`` (or ``want``, for a unit that depends on another value)."""
    want = want or UNITS[key]
    if want is None and q.unit is not None:  # a file of points: its unit is ``point_unit``
        raise InputError(path, "give the unit of the points as point_unit = \"m\" | \"cm\" | \"mm\".")
    if want is not None and q.unit is not None and q.unit.replace(" ", "") != want.replace(" ", ""):
        raise InputError(path, f"unit {q.unit!r} is not accepted; give the value in {want}.")


def model_from_dict(data: dict[str, Any], source: str = "") -> KneeModel:
    try:
        spec = ModelSpec.model_validate(data)
    except ValidationError as exc:
        raise input_error_from(exc, "model", quantity_paths=True) from None
    prov: dict[str, Any] = {}

    def take(path: str, key: str, q: _Quantity, want: str | None = None):
        _check_unit(path, key, q, want)
        prov[path] = {"status": q.status or "user", "source": q.source or source}
        return q.value

    def profile(sec: str, ps: ProfileSpec) -> PolynomialProfile:
        if ps.points is not None:
            from ..fit import fit_profile_csv

            csv = Path(take(f"{sec}.points", f"{sec}.points", ps.points))
            if not csv.is_absolute() and source:
                csv = Path(source).parent / csv
            fit = fit_profile_csv(csv, unit=ps.point_unit, confidence=ps.confidence, max_degree=ps.max_degree)
            coeffs = list(fit.coefficients)
            dom = take(f"{sec}.domain", f"{sec}.domain", ps.domain) if ps.domain is not None else list(fit.x_range)
            prov[f"{sec}.coefficients"] = {"status": prov[f"{sec}.points"]["status"], "source": f"fitted to {csv}",
                                           "fit": fit.to_dict()}
        else:
            coeffs = take(f"{sec}.coefficients", f"{sec}.coefficients", ps.coefficients)
            dom = take(f"{sec}.domain", f"{sec}.domain", ps.domain)
        try:
            return PolynomialProfile(tuple(coeffs), dom)
        except InputError as exc:
            raise InputError(f"{sec}.{exc.field}", str(exc).split(": ", 1)[1]) from None

    tibia = Tibia(take("tibia.mass", "tibia.mass", spec.tibia.mass), take("tibia.inertia", "tibia.inertia", spec.tibia.inertia))
    fem = profile("femur_profile", spec.femur_profile)
    tib = profile("tibia_profile", spec.tibia_profile)
    start = StartContact(take("start.femur_x", "start.femur_x", spec.start.femur_x), take("start.tibia_x", "start.tibia_x", spec.start.tibia_x))
    if not spec.ligaments:
        raise InputError("ligaments", "the model has no ligaments; give at least one [ligaments.<NAME>] table.")
    ligs = []
    for name, ls in spec.ligaments.items():
        base = f"ligaments.{name}"
        law = LigamentLaw.from_key(ls.law)
        opt = _law_values(base, ls, _law_keys(law), take)
        ligs.append(Ligament(name=name, tibia=take(f"{base}.tibia", "tibia", ls.tibia),
                             femur=take(f"{base}.femur", "femur", ls.femur), law=law, bundle=ls.bundle, **opt))
    gravity = (0.0, 0.0)
    if spec.gravity is not None:
        gravity = tuple(take("gravity.acceleration", "gravity.acceleration", spec.gravity.acceleration))
    loads = tuple(body_loads(spec.loads, take, source))
    def contact_law(base: str, cs: ContactSpec | None) -> TibiofemoralContact:
        if cs is None:
            return TibiofemoralContact()
        own = {p.file_key: p for p in ContactLaw.from_key(cs.law).parameters}  # a key's unit is its own law's
        given = {p.file_key: own.get(p.file_key, p) for p in contact_parameters().values() if getattr(cs, p.file_key) is not None}
        bare = {p.name: getattr(cs, k) for k, p in given.items() if not p.quantity}  # (a bare number: no provenance)
        known = {p.name: p.default for p in contact_parameters().values() if not p.quantity} | bare
        kw = {p.name: take(f"{base}.{k}", f"contact.{k}", getattr(cs, k), p.unit_for(known))
              for k, p in given.items() if p.quantity} | bare
        try:
            return TibiofemoralContact(ContactLaw.from_key(cs.law), **kw)
        except InputError as exc:
            raise InputError(f"{base}.{exc.field.split('.')[-1]}", str(exc).split(": ", 1)[1]) from None

    contact = contact_law("contact", spec.contact)
    patella = None if spec.patella is None else _patella(spec.patella, take, profile, contact_law)
    return KneeModel(name=spec.meta.name, tibia=tibia, femur_profile=fem, tibia_profile=tib,
                     ligaments=tuple(ligs), start=start, gravity=gravity, loads=loads, contact=contact, patella=patella,
                     **_solver_defaults(spec.solver, take),
                     provenance=prov, citation=spec.meta.citation)


def _law_values(base: str, spec, keys: dict[str, Param], take) -> dict[str, Any]:
    """attribute -> value of the law parameters a ligament or tendon table gives (``keys``: file
    key -> declared parameter), each checked against the declaration's unit."""
    return {p.name: take(f"{base}.{k}", k, getattr(spec, k), p.unit) for k, p in keys.items() if getattr(spec, k) is not None}


def _solver_defaults(sv: SolverSpec | None, take) -> dict[str, Any]:
    """The KneeModel keywords of a ``[solver]`` section: the model's own dt, integrator, rho_inf."""
    if sv is None:
        return {}
    out: dict[str, Any] = {"recommended_integrator": sv.integrator}
    if sv.dt is not None:
        out["recommended_dt"] = take("solver.dt", "solver.dt", sv.dt)
    if sv.rho_inf is not None:
        out["recommended_rho_inf"] = take("solver.rho_inf", "solver.rho_inf", sv.rho_inf)
    return out


def _patella(ps: PatellaSpec, take, profile, contact_law) -> Patella:
    """The :class:`Patella` of a ``[patella]`` section (``take`` records units and provenance)."""
    b = "patella"
    t = ps.tendon
    law = LigamentLaw.from_key(t.law)
    keys = _tendon_keys(law)
    for key in _TENDON_KEYS:
        if getattr(t, key) is not None and key not in keys:
            raise InputError(f"{b}.tendon.{key}", f"the {law.key} law has no {key}.")
    tendon = Tendon(patella=tuple(take(f"{b}.tendon.patella", "patella", t.patella)),
                    tibia=tuple(take(f"{b}.tendon.tibia", "tibia", t.tibia)), law=law,
                    **_law_values(f"{b}.tendon", t, keys, take))
    tr = ps.trochlea
    origin = take(f"{b}.trochlea.frame_origin", f"{b}.trochlea.frame_origin", tr.frame_origin)
    angle = math.radians(take(f"{b}.trochlea.frame_angle", f"{b}.trochlea.frame_angle", tr.frame_angle))
    return Patella(
        mass=take(f"{b}.mass", f"{b}.mass", ps.mass), inertia=take(f"{b}.inertia", f"{b}.inertia", ps.inertia),
        profile=profile(f"{b}.profile", ps.profile), trochlea=profile(f"{b}.trochlea", tr),
        trochlea_frame=(origin[0], origin[1], angle),
        start=(take(f"{b}.start.trochlea_u", f"{b}.start.trochlea_u", ps.start.trochlea_u),
               take(f"{b}.start.patella_x", f"{b}.start.patella_x", ps.start.patella_x)),
        tendon=tendon,
        quadriceps_patella=tuple(take(f"{b}.quadriceps.patella", "quadriceps.patella", ps.quadriceps.patella)),
        quadriceps_femur=tuple(take(f"{b}.quadriceps.femur", "quadriceps.femur", ps.quadriceps.femur)),
        contact=contact_law(f"{b}.contact", ps.contact),
    )


def body_loads(specs: list[LoadSpec], take, source: str) -> list[BodyLoad]:
    """The :class:`BodyLoad` s of ``[[loads]]`` entries (``take`` records units and provenance)."""
    out = []
    for k, ls in enumerate(specs):
        base = f"loads.{k}"
        name = ls.name or f"load{k}"
        if ls.shape == LoadShape.TABLE.key:
            csv = Path(take(f"{base}.file", "load.file", ls.file))
            if not csv.is_absolute() and source:
                csv = Path(source).parent / csv
            history = TabulatedLoad.from_csv(csv, outside=ls.outside or "zero")
        else:
            start = take(f"{base}.start", "load.start", ls.start) if ls.start is not None else 0.0
            try:
                history = pulse(ls.shape, take(f"{base}.amplitude", f"load.amplitude.{ls.kind}", ls.amplitude),
                                take(f"{base}.duration", "load.duration", ls.duration), decay=ls.decay, start=start)
            except InputError as exc:
                raise InputError(f"{base}.{exc.field.split('.')[-1]}", str(exc).split(": ", 1)[1]) from None
        kind = BodyLoadKind[ls.kind.upper()]
        geo: dict[str, Any] = {}
        if ls.direction is not None:
            geo["direction"] = tuple(take(f"{base}.direction", "load.direction", ls.direction))
        if ls.point is not None:
            geo["point"] = tuple(take(f"{base}.point", "load.point", ls.point))
        if ls.tibia is not None:
            geo["point"] = tuple(take(f"{base}.tibia", "load.tibia", ls.tibia))
        if ls.body == "patella" and ls.kind == "line" and ls.point is None:
            raise InputError(f"{base}.point", "a line load on the patella names its patella point as point = [x'', y''] (m).")
        if ls.femur is not None:
            geo["femur"] = tuple(take(f"{base}.femur", "load.femur", ls.femur))
        if kind == BodyLoadKind.MOMENT:
            geo["direction"] = (-1.0, 0.0)  # positive extends
        try:
            out.append(BodyLoad(name, history, kind, 0 if ls.body == "tibia" else PATELLA, **geo))
        except InputError as exc:
            raise InputError(f"{base}.{exc.field.split('.')[-1]}", str(exc).split(": ", 1)[1]) from None
    return out


def load_loads(path: str | Path) -> list[BodyLoad]:
    """The loads of a separate loads file (``[[loads]]`` entries, as in a model file)."""
    data = read_toml(path, "loads")
    try:
        spec = LoadsFileSpec.model_validate(data)
    except ValidationError as exc:
        raise input_error_from(exc, "loads", quantity_paths=True) from None

    def take(field: str, key: str, q: _Quantity):
        _check_unit(field, key, q)
        return q.value

    return body_loads(spec.loads, take, str(path))

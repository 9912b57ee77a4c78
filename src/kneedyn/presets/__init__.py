"""Presets: TOML model files with the provenance of every value.

A model file has the sections ``[meta]``, ``[tibia]``, ``[femur_profile]``,
``[tibia_profile]``, ``[start]`` and one ``[ligaments.<NAME>]`` table per ligament (any number).
Each value is either a bare number/array in SI units or a table
``{ value = ..., unit = "...", status = "transcribed|reading|reconstructed|assumed|user",
source = "..." }``; a ``unit``, when given, must be the SI unit the field expects. Unknown keys
are errors.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, ValidationError, conlist, model_validator

from ..errors import InputError, input_error_from
from ..tables import read_toml
from ..model.knee import KneeModel, StartContact, Tibia
from ..model.ligaments import Ligament, LigamentLaw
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


class LigamentSpec(_Section):
    law: Literal["quadratic"] = "quadratic"
    stiffness: QFloat
    tibia: QPair
    femur: QPair
    prestrain: QFloat = QFloat(value=0.0)


class ModelSpec(_Section):
    meta: MetaSpec
    tibia: TibiaSpec
    femur_profile: ProfileSpec
    tibia_profile: ProfileSpec
    start: StartSpec
    ligaments: dict[str, LigamentSpec]


#: the SI unit each quantity must be given in
UNITS: dict[str, str | None] = {
    "tibia.mass": "kg", "tibia.inertia": "kg m^2",
    "femur_profile.coefficients": "m^(1-k)", "femur_profile.domain": "m", "femur_profile.points": None,
    "tibia_profile.coefficients": "m^(1-k)", "tibia_profile.domain": "m", "tibia_profile.points": None,
    "start.femur_x": "m", "start.tibia_x": "m",
    "stiffness": "N/m^2", "tibia": "m", "femur": "m", "prestrain": "1",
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


def _check_unit(path: str, key: str, q: _Quantity) -> None:
    want = UNITS[key]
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

    def take(path: str, key: str, q: _Quantity):
        _check_unit(path, key, q)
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
    ligs = []
    for name, ls in spec.ligaments.items():
        base = f"ligaments.{name}"
        ligs.append(Ligament(
            name=name,
            stiffness=take(f"{base}.stiffness", "stiffness", ls.stiffness),
            tibia=take(f"{base}.tibia", "tibia", ls.tibia),
            femur=take(f"{base}.femur", "femur", ls.femur),
            prestrain=take(f"{base}.prestrain", "prestrain", ls.prestrain),
            law=LigamentLaw[ls.law.upper()],
        ))
    return KneeModel(name=spec.meta.name, tibia=tibia, femur_profile=fem, tibia_profile=tib,
                     ligaments=tuple(ligs), start=start, provenance=prov, citation=spec.meta.citation)

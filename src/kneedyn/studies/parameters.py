"""Changing one model or load value by its dotted path, as sweeps and calibrations do.

The paths of a law's parameters come from the law's declaration (``LigamentLaw.parameters``,
``ContactLaw.parameters``, :class:`kneedyn.model.params.Param`): ``ligaments.<NAME>.<parameter>``
(``stiffness``; ``transition_strain`` and ``damping`` of ``blankevoort1991``; the reference it
gives its slack length by: ``prestrain``, ``reference_force`` or ``slack_length``) and
``ligaments.<NAME>.tibia_x|tibia_y|femur_x|femur_y``; ``contact.<parameter>`` of the model's
contact law; for a model with a patella, ``patella.tendon.<parameter>`` and
``patella.contact.<parameter>`` the same way. Then ``tibia.mass``, ``tibia.inertia``;
``start.femur_x|tibia_x``; ``femur_profile.c<k>``, ``tibia_profile.c<k>`` (the x^k coefficient);
``load.amplitude|duration|decay``; ``patella.mass``, ``patella.inertia``,
``patella.quadriceps.patella_x|...``, ``patella.start.trochlea_u|patella_x``.
:func:`parameter_paths` lists a model's paths; any other path is refused with a sentence.
Every change returns new frozen objects; the base model is never touched.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from ..errors import InputError
from ..model.contact import ContactLaw, TibiofemoralContact
from ..model.knee import KneeModel
from ..model.ligaments import LigamentLaw
from ..model.params import Param

LOAD_FIELDS = ("amplitude", "duration", "decay")
_LOAD_UNITS = {"amplitude": "N", "duration": "s", "decay": "1"}
#: the points of a two-point element, varied by coordinate
_POINT_FIELDS = ("_x", "_y")
#: a patella's own paths (not a law's): path -> unit
PATELLA_PATHS: dict[str, str] = {
    "patella.mass": "kg", "patella.inertia": "kg m^2",
    "patella.tendon.tibia_x": "m", "patella.tendon.tibia_y": "m", "patella.tendon.patella_x": "m", "patella.tendon.patella_y": "m",
    "patella.quadriceps.patella_x": "m", "patella.quadriceps.patella_y": "m", "patella.quadriceps.femur_x": "m",
    "patella.quadriceps.femur_y": "m", "patella.start.trochlea_u": "m", "patella.start.patella_x": "m",
}


def law_paths(element, law: LigamentLaw) -> dict[str, Param]:
    """field -> declared parameter of a ligament or tendon: its law's parameters and the
    reference it gives its slack length by (a strain unless it gives a force or a length)."""
    refs = [p for p in law.references if p.optional and getattr(element, p.name) is not None]
    refs = refs or [p for p in law.references if not p.optional]
    return {p.name: p for p in (*law.parameters, *refs)}


def contact_paths(contact: TibiofemoralContact) -> dict[str, Param]:
    """field -> declared parameter of a contact (its law's, those it has a value of)."""
    return {p.name: p for p in contact.law.parameters if getattr(contact, p.name) is not None}


def parameter_paths(model: KneeModel) -> dict[str, str]:
    """Every path :func:`with_values` can vary on ``model`` -> its SI unit (a profile's coefficients
    up to its degree; ``c<k>`` beyond it may be given too)."""
    out: dict[str, str] = {f"tibia.{k}": u for k, u in (("mass", "kg"), ("inertia", "kg m^2"))}
    out.update({f"start.{k}": "m" for k in ("femur_x", "tibia_x")})
    for head in ("femur_profile", "tibia_profile"):
        out.update({f"{head}.c{k}": f"m^(1-{k})" for k in range(len(getattr(model, head).coefficients))})
    for lig in model.ligaments:
        base = f"ligaments.{lig.name}"
        out.update({f"{base}.{k}": p.unit for k, p in law_paths(lig, lig.law).items()})
        out.update({f"{base}.{pt}{c}": "m" for pt in ("tibia", "femur") for c in _POINT_FIELDS})
    out.update({f"contact.{k}": q.unit for k, q in contact_paths(model.contact).items()})
    p = model.patella
    if p is not None:
        out.update(PATELLA_PATHS)
        out.update({f"patella.tendon.{k}": q.unit for k, q in law_paths(p.tendon, p.tendon.law).items()})
        out.update({f"patella.contact.{k}": q.unit for k, q in contact_paths(p.contact).items()})
    out.update({f"load.{k}": _LOAD_UNITS[k] for k in LOAD_FIELDS})
    return out


def _refuse_contact(path: str, what: str, contact: TibiofemoralContact, name: str) -> None:
    """The sentence for a contact parameter the model's contact law does not have (or has no value of)."""
    laws = [law for law in ContactLaw if any(p.name == name for p in law.parameters)]
    if contact.law in laws:
        raise InputError(path, f"the {what} ({contact.law.key}) has no {name} given, so there is none to vary; give it one "
                         "in its model file.")
    if not laws:
        raise InputError(path, f"no contact law has a parameter {name!r}.")
    raise InputError(path, f"the {what} is {contact.law.key}: give it [contact] law = "
                     f"{' or '.join(repr(l.key) for l in laws)} in its model file to vary its {name} (a "
                     f"{contact.law.key} contact has no {name}).")


def _refuse(model: KneeModel, path: str) -> None:
    head, *rest = path.split(".")
    if head == "contact" and len(rest) == 1:
        _refuse_contact(path, "model's contact", model.contact, rest[0])
    if head == "ligaments" and len(rest) == 2:
        lig = model.ligament(rest[0])
        known = [k.rsplit(".", 1)[1] for k in parameter_paths(model) if k.startswith(f"ligaments.{rest[0]}.")]
        raise InputError(path, f"ligament {rest[0]} ({lig.law.key} law) has no parameter {rest[1]!r} to vary; its "
                         f"parameters are {', '.join(known)}.")
    if head == "patella":
        if model.patella is None:
            raise InputError(path, f"the model {model.name!r} has no patella.")
        if len(rest) == 2 and rest[0] == "contact":
            _refuse_contact(path, "patellofemoral contact", model.patella.contact, rest[1])
    raise InputError(path, "not a parameter path kneedyn can vary (see the sweep documentation for the list).")


def base_value(model: KneeModel, load: dict[str, Any], path: str, known: dict[str, str] | None = None) -> float:
    """The current value at ``path`` (SI). ``known``: :func:`parameter_paths` of ``model``, if the
    caller has it (a sweep's run checks several paths against one model)."""
    head, *rest = path.split(".")
    if head == "load" and len(rest) == 1 and rest[0] in LOAD_FIELDS:
        return float(load.get(rest[0], 4.73 if rest[0] == "decay" else 0.0))
    if head in ("femur_profile", "tibia_profile") and len(rest) == 1 and rest[0][:1] == "c" and rest[0][1:].isdigit():
        coeffs = getattr(model, head).coefficients
        k = int(rest[0][1:])
        return coeffs[k] if k < len(coeffs) else 0.0
    if head == "ligaments" and len(rest) == 2:
        model.ligament(rest[0])  # (an unknown ligament: its own sentence)
    if path not in (parameter_paths(model) if known is None else known):
        _refuse(model, path)
    if head in ("tibia", "start"):
        return getattr(getattr(model, head), rest[0])
    if head == "contact":
        return getattr(model.contact, rest[0])
    if head == "ligaments":
        return _element_value(model.ligament(rest[0]), rest[1], ("tibia", "femur"))
    p = model.patella
    if len(rest) == 1:
        return getattr(p, rest[0])
    group, fld = rest
    if group == "tendon":
        return _element_value(p.tendon, fld, ("tibia", "patella"))
    if group == "contact":
        return getattr(p.contact, fld)
    if group == "quadriceps":
        point = p.quadriceps_patella if fld.startswith("patella") else p.quadriceps_femur
        return point[0] if fld.endswith("_x") else point[1]
    return p.start[0] if fld == "trochlea_u" else p.start[1]


def _element_value(element, fld: str, points: tuple[str, str]) -> float:
    for pt in points:
        if fld in (f"{pt}_x", f"{pt}_y"):
            return getattr(element, pt)[0 if fld.endswith("_x") else 1]
    return getattr(element, fld)


def _element_changes(element, f: dict[str, float], points: tuple[str, str]) -> dict[str, Any]:
    """The keywords of :func:`dataclasses.replace` for field changes ``f`` of a ligament or tendon."""
    point_fields = {f"{pt}{c}" for pt in points for c in _POINT_FIELDS}  # once, not once per field
    kw = {k: v for k, v in f.items() if k not in point_fields}
    for which in points:
        x, y = getattr(element, which)
        if f"{which}_x" in f or f"{which}_y" in f:
            kw[which] = (f.get(f"{which}_x", x), f.get(f"{which}_y", y))
    return kw


def _with_patella(p, changes: dict[str, float]):
    """A new :class:`~kneedyn.model.patella.Patella` with ``changes`` (path -> value) applied."""
    own = {k.split(".")[1]: v for k, v in changes.items() if k.count(".") == 1}
    groups: dict[str, dict[str, float]] = {}
    for k, v in changes.items():
        if k.count(".") == 2:
            groups.setdefault(k.split(".")[1], {})[k.split(".")[2]] = v
    if "tendon" in groups:
        own["tendon"] = dataclasses.replace(p.tendon, **_element_changes(p.tendon, groups["tendon"], ("tibia", "patella")))
    if "quadriceps" in groups:
        quad = groups["quadriceps"]
        own["quadriceps_patella"] = (quad.get("patella_x", p.quadriceps_patella[0]), quad.get("patella_y", p.quadriceps_patella[1]))
        own["quadriceps_femur"] = (quad.get("femur_x", p.quadriceps_femur[0]), quad.get("femur_y", p.quadriceps_femur[1]))
    if "contact" in groups:
        own["contact"] = dataclasses.replace(p.contact, **groups["contact"])
    if "start" in groups:
        start = groups["start"]
        own["start"] = (start.get("trochlea_u", p.start[0]), start.get("patella_x", p.start[1]))
    return dataclasses.replace(p, **own)


def with_value(model: KneeModel, load: dict[str, Any], path: str, value: float) -> tuple[KneeModel, dict[str, Any]]:
    """(model, load) with ``path`` set to ``value``; checks the path like :func:`base_value`."""
    return with_values(model, load, (path,), (value,))


def with_values(model: KneeModel, load: dict[str, Any], paths, values) -> tuple[KneeModel, dict[str, Any]]:
    """(model, load) with every ``paths[i]`` set to ``values[i]``, in one new model (a sweep's
    run changes several values: the model is built and checked once, not once per value)."""
    load = dict(load)
    parts: dict[str, dict[str, Any]] = {}  # tibia / start / contact: field -> value
    coeffs: dict[str, list[float]] = {}
    ligs: dict[str, dict[str, Any]] = {}
    patella: dict[str, float] = {}
    known = parameter_paths(model)  # once per run, not once per path (0.3 ms of a 3 ms run otherwise)
    for path, value in zip(paths, values):
        base_value(model, load, path, known)  # validates the path
        value = float(value)
        head, *rest = path.split(".")
        if head == "patella":
            patella[path] = value
        elif head == "load":
            load[rest[0]] = value
        elif head in ("tibia", "start", "contact"):
            parts.setdefault(head, {})[rest[0]] = value
        elif head in ("femur_profile", "tibia_profile"):
            c = coeffs.setdefault(head, list(getattr(model, head).coefficients))
            k = int(rest[0][1:])
            c.extend([0.0] * max(0, k + 1 - len(c)))
            c[k] = value
        else:
            ligs.setdefault(rest[0], {})[rest[1]] = value
    if not (parts or coeffs or ligs or patella):
        return model, load
    changes: dict[str, Any] = {head: dataclasses.replace(getattr(model, head), **f) for head, f in parts.items()}
    if patella:
        changes["patella"] = _with_patella(model.patella, patella)
    for head, c in coeffs.items():
        changes[head] = dataclasses.replace(getattr(model, head), coefficients=tuple(c))
    if ligs:
        changes["ligaments"] = tuple(dataclasses.replace(lig, **_element_changes(lig, ligs[lig.name], ("tibia", "femur")))
                                     if lig.name in ligs else lig for lig in model.ligaments)
    return model.replace(**changes), load


def _declared_units(params) -> str:
    """The unit of a parameter name over the laws that declare it ("N/m^2 (quadratic) or N (blankevoort1991)")."""
    units: dict[str, list[str]] = {}
    for law, p in params:
        units.setdefault(p.unit, []).append(law.key)
    if len(units) == 1:
        return next(iter(units))
    return " or ".join(f"{u} ({', '.join(laws)})" for u, laws in units.items())


def parameter_unit(path: str, model: KneeModel | None = None) -> str:
    """SI unit of the value at ``path`` (``m^(1-k)`` for a profile coefficient c<k>); with the
    ``model``, the unit of its own law (else every law's that declares the parameter)."""
    if model is not None and path in parameter_paths(model):
        return parameter_paths(model)[path]
    head, *rest = path.split(".")
    last = rest[-1] if rest else head
    if path in PATELLA_PATHS:
        return PATELLA_PATHS[path]
    if head in ("femur_profile", "tibia_profile"):
        return f"m^(1-{last[1:]})"
    if head == "start" or last.endswith(_POINT_FIELDS):
        return "m"
    if head == "tibia":
        return {"mass": "kg", "inertia": "kg m^2"}.get(last, "1")
    if head == "load":
        return _LOAD_UNITS.get(last, "1")
    if head == "contact" or path.startswith("patella.contact."):
        return _declared_units([(law, p) for law in ContactLaw for p in law.parameters if p.name == last]) or "1"
    return _declared_units([(law, p) for law in LigamentLaw for p in (*law.parameters, *law.references)
                            if p.name == last]) or "1"

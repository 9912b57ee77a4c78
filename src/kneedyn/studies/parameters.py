"""Changing one model or load value by its dotted path, as sweeps and calibrations do.

Paths: ``tibia.mass``, ``tibia.inertia``; ``ligaments.<NAME>.stiffness|prestrain|tibia_x|
tibia_y|femur_x|femur_y``; ``start.femur_x|tibia_x``; ``femur_profile.c<k>``,
``tibia_profile.c<k>`` (the x^k coefficient); ``contact.stiffness|exponent|dissipation`` (a compliant
contact); ``load.amplitude|duration|decay``; for a model with a patella, :data:`PATELLA_PATHS`
(``patella.mass``, ``patella.tendon.stiffness``, ``patella.quadriceps.femur_x``, ...). Every change
returns new frozen objects; the base model is never touched.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from ..errors import InputError
from ..model.contact import ContactLaw
from ..model.knee import KneeModel

LOAD_FIELDS = ("amplitude", "duration", "decay")
#: a patella's paths: patella.<group>.<field> (group "" for the body's own mass and inertia) -> unit
PATELLA_PATHS: dict[str, str] = {
    "patella.mass": "kg", "patella.inertia": "kg m^2",
    "patella.tendon.stiffness": "law", "patella.tendon.prestrain": "1", "patella.tendon.damping": "N s",
    "patella.tendon.tibia_x": "m", "patella.tendon.tibia_y": "m", "patella.tendon.patella_x": "m", "patella.tendon.patella_y": "m",
    "patella.quadriceps.patella_x": "m", "patella.quadriceps.patella_y": "m", "patella.quadriceps.femur_x": "m",
    "patella.quadriceps.femur_y": "m", "patella.contact.stiffness": "N/m^exponent", "patella.contact.dissipation": "s/m",
    "patella.start.trochlea_u": "m", "patella.start.patella_x": "m",
}


def _patella_value(model: KneeModel, path: str) -> float:
    p = model.patella
    if p is None:
        raise InputError(path, f"the model {model.name!r} has no patella.")
    parts = path.split(".")
    if len(parts) == 2:
        return getattr(p, parts[1])
    group, fld = parts[1], parts[2]
    if group == "tendon":
        if fld in ("stiffness", "prestrain", "damping"):
            return getattr(p.tendon, fld)
        point = p.tendon.tibia if fld.startswith("tibia") else p.tendon.patella
    elif group == "quadriceps":
        point = p.quadriceps_patella if fld.startswith("patella") else p.quadriceps_femur
    elif group == "contact":
        if p.contact.foundation:
            raise InputError(path, "an elastic-foundation contact's stiffness follows from its layer, which sweeps do not "
                             "vary yet.")
        if p.contact.law in (ContactLaw.RIGID, ContactLaw.RIGID_UNILATERAL):
            raise InputError(path, f"the patellofemoral contact is {p.contact.law.key}: it has no stiffness or dissipation "
                             "to vary.")
        return getattr(p.contact, fld)
    else:  # start
        return p.start[0] if fld == "trochlea_u" else p.start[1]
    return point[0] if fld.endswith("_x") else point[1]


def _with_patella(p, changes: dict[str, float]):
    """A new :class:`~kneedyn.model.patella.Patella` with ``changes`` (path -> value) applied."""
    own = {k.split(".")[1]: v for k, v in changes.items() if k.count(".") == 1}
    tendon = {k.split(".")[2]: v for k, v in changes.items() if k.startswith("patella.tendon.")}
    quad = {k.split(".")[2]: v for k, v in changes.items() if k.startswith("patella.quadriceps.")}
    contact = {k.split(".")[2]: v for k, v in changes.items() if k.startswith("patella.contact.")}
    start = {k.split(".")[2]: v for k, v in changes.items() if k.startswith("patella.start.")}

    def point(old, prefix, f):
        return (f.get(f"{prefix}_x", old[0]), f.get(f"{prefix}_y", old[1]))

    if tendon:
        kw = {k: tendon[k] for k in ("stiffness", "prestrain", "damping") if k in tendon}
        own["tendon"] = dataclasses.replace(p.tendon, tibia=point(p.tendon.tibia, "tibia", tendon),
                                            patella=point(p.tendon.patella, "patella", tendon), **kw)
    if quad:
        own["quadriceps_patella"] = point(p.quadriceps_patella, "patella", quad)
        own["quadriceps_femur"] = point(p.quadriceps_femur, "femur", quad)
    if contact:
        own["contact"] = dataclasses.replace(p.contact, **contact)
    if start:
        own["start"] = (start.get("trochlea_u", p.start[0]), start.get("patella_x", p.start[1]))
    return dataclasses.replace(p, **own)
LIGAMENT_FIELDS = ("stiffness", "prestrain", "tibia_x", "tibia_y", "femur_x", "femur_y")


def base_value(model: KneeModel, load: dict[str, Any], path: str) -> float:
    """The current value at ``path`` (SI)."""
    head, *rest = path.split(".")
    if head == "load" and len(rest) == 1 and rest[0] in LOAD_FIELDS:
        return float(load.get(rest[0], 4.73 if rest[0] == "decay" else 0.0))
    if head == "patella" and path in PATELLA_PATHS:
        return _patella_value(model, path)
    if head == "tibia" and rest in (["mass"], ["inertia"]):
        return getattr(model.tibia, rest[0])
    if head == "start" and rest in (["femur_x"], ["tibia_x"]):
        return getattr(model.start, rest[0])
    if head == "contact" and rest == ["restitution"]:
        if model.contact.restitution is None:
            raise InputError(path, f"the model's contact ({model.contact.law.key}) has no restitution: it belongs to "
                             "law = \"rigid-unilateral\", \"lankarani-nikravesh\", \"flores\" or a hunt-crossley "
                             "contact given one.")
        return model.contact.restitution
    if head == "contact" and rest in (["stiffness"], ["exponent"], ["dissipation"]):
        if model.contact.law in (ContactLaw.RIGID, ContactLaw.RIGID_UNILATERAL):
            raise InputError(path, f"the model's contact is {model.contact.law.key}: give it [contact] law = \"hertz\" "
                             "in its model file to vary its stiffness or exponent.")
        if model.contact.foundation:
            raise InputError(path, f"an {model.contact.law.key} contact's stiffness follows from its layer (modulus, "
                             "poisson, thickness, width), which sweeps do not vary yet.")
        return getattr(model.contact, rest[0])
    if head in ("femur_profile", "tibia_profile") and len(rest) == 1 and rest[0][:1] == "c" and rest[0][1:].isdigit():
        coeffs = getattr(model, head).coefficients
        k = int(rest[0][1:])
        return coeffs[k] if k < len(coeffs) else 0.0
    if head == "ligaments" and len(rest) == 2 and rest[1] in LIGAMENT_FIELDS:
        lig = model.ligament(rest[0])
        fld = rest[1]
        if fld in ("stiffness", "prestrain"):
            return getattr(lig, fld)
        point = lig.tibia if fld.startswith("tibia") else lig.femur
        return point[0] if fld.endswith("_x") else point[1]
    raise InputError(path, "not a parameter path kneedyn can vary (see the sweep documentation for the list).")


def with_value(model: KneeModel, load: dict[str, Any], path: str, value: float) -> tuple[KneeModel, dict[str, Any]]:
    """(model, load) with ``path`` set to ``value``; checks the path like :func:`base_value`."""
    return with_values(model, load, (path,), (value,))


def with_values(model: KneeModel, load: dict[str, Any], paths, values) -> tuple[KneeModel, dict[str, Any]]:
    """(model, load) with every ``paths[i]`` set to ``values[i]``, in one new model (a sweep's
    run changes several values: the model is built and checked once, not once per value)."""
    load = dict(load)
    parts: dict[str, dict[str, Any]] = {}  # tibia / start: field -> value
    coeffs: dict[str, list[float]] = {}
    ligs: dict[str, dict[str, Any]] = {}
    patella: dict[str, float] = {}
    for path, value in zip(paths, values):
        base_value(model, load, path)  # validates the path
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
        out = []
        for lig in model.ligaments:
            f = ligs.get(lig.name)
            if f:
                kw = {k: f[k] for k in ("stiffness", "prestrain") if k in f}
                for which in ("tibia", "femur"):
                    x, y = getattr(lig, which)
                    if f"{which}_x" in f or f"{which}_y" in f:
                        kw[which] = (f.get(f"{which}_x", x), f.get(f"{which}_y", y))
                lig = dataclasses.replace(lig, **kw)
            out.append(lig)
        changes["ligaments"] = tuple(out)
    return model.replace(**changes), load


_FIELD_UNITS = {"stiffness": "N/m^2", "prestrain": "1", "tibia_x": "m", "tibia_y": "m", "femur_x": "m", "femur_y": "m",
                "mass": "kg", "inertia": "kg m^2", "amplitude": "N", "duration": "s", "decay": "1", "exponent": "1", "dissipation": "s/m", "restitution": "1"}


def parameter_unit(path: str) -> str:
    """SI unit of the value at ``path`` (``m^(1-k)`` for a profile coefficient c<k>)."""
    last = path.rsplit(".", 1)[-1]
    if path in PATELLA_PATHS:
        return "N/m^2 (quadratic) or N (blankevoort1991)" if PATELLA_PATHS[path] == "law" else PATELLA_PATHS[path]
    if path.startswith(("femur_profile.", "tibia_profile.")):
        return f"m^(1-{last[1:]})"
    if path.startswith("start."):
        return "m"
    if path == "contact.stiffness":
        return "N/m^exponent"
    return _FIELD_UNITS.get(last, "1")

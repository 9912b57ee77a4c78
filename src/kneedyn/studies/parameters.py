"""Changing one model or load value by its dotted path, as sweeps and calibrations do.

Paths: ``tibia.mass``, ``tibia.inertia``; ``ligaments.<NAME>.stiffness|prestrain|tibia_x|
tibia_y|femur_x|femur_y``; ``start.femur_x|tibia_x``; ``femur_profile.c<k>``,
``tibia_profile.c<k>`` (the x^k coefficient); ``contact.stiffness|exponent|dissipation`` (a compliant
contact); ``load.amplitude|duration|decay``. Every change
returns new frozen objects; the base model is never touched.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from ..errors import InputError
from ..model.contact import ContactLaw
from ..model.knee import KneeModel

LOAD_FIELDS = ("amplitude", "duration", "decay")
LIGAMENT_FIELDS = ("stiffness", "prestrain", "tibia_x", "tibia_y", "femur_x", "femur_y")


def base_value(model: KneeModel, load: dict[str, Any], path: str) -> float:
    """The current value at ``path`` (SI)."""
    head, *rest = path.split(".")
    if head == "load" and len(rest) == 1 and rest[0] in LOAD_FIELDS:
        return float(load.get(rest[0], 4.73 if rest[0] == "decay" else 0.0))
    if head == "tibia" and rest in (["mass"], ["inertia"]):
        return getattr(model.tibia, rest[0])
    if head == "start" and rest in (["femur_x"], ["tibia_x"]):
        return getattr(model.start, rest[0])
    if head == "contact" and rest in (["stiffness"], ["exponent"], ["dissipation"]):
        if model.contact.law == ContactLaw.RIGID:
            raise InputError(path, "the model's contact is rigid: give it [contact] law = \"hertz\" in its model file "
                             "to vary its stiffness or exponent.")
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
    for path, value in zip(paths, values):
        base_value(model, load, path)  # validates the path
        value = float(value)
        head, *rest = path.split(".")
        if head == "load":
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
    if not (parts or coeffs or ligs):
        return model, load
    changes: dict[str, Any] = {head: dataclasses.replace(getattr(model, head), **f) for head, f in parts.items()}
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
                "mass": "kg", "inertia": "kg m^2", "amplitude": "N", "duration": "s", "decay": "1", "exponent": "1", "dissipation": "s/m"}


def parameter_unit(path: str) -> str:
    """SI unit of the value at ``path`` (``m^(1-k)`` for a profile coefficient c<k>)."""
    last = path.rsplit(".", 1)[-1]
    if path.startswith(("femur_profile.", "tibia_profile.")):
        return f"m^(1-{last[1:]})"
    if path.startswith("start."):
        return "m"
    if path == "contact.stiffness":
        return "N/m^exponent"
    return _FIELD_UNITS.get(last, "1")

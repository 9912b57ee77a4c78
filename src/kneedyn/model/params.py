"""One declaration per parameter: what a law's parameter is called, its unit, bounds, default and slot.

Each law declares its parameters once, as a tuple of :class:`Param` (the ligament laws in
:mod:`.ligaments`, ``LigamentLaw.parameters``; the contact laws in :mod:`.contact`,
``ContactLaw.parameters``). Everything else reads that declaration: the element's own checks
and its parameter row for the compiled code (``slot``), the model file's keys, units and
messages (:mod:`kneedyn.presets`), the record a result file keeps (``to_dict`` / ``from_dict``,
``describe``), the OpenSim mapping (``osim``) and the sweep paths
(:mod:`kneedyn.studies.parameters`). Plain Python: the compiled kernels see only the rows.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, Iterable

from ..errors import InputError


@dataclass(frozen=True)
class Param:
    """One parameter of a law.

    name : the element's attribute and the parameter's name in sweep paths.
    unit : its SI unit (``"1"`` for a pure number); a unit may name another parameter of the law
        (``"N/m^exponent"``), which :meth:`unit_for` fills in.
    slot : its slot in the compiled parameter row (None: not in the row, or only through a value
        derived from it).
    lower, upper : the bounds (None: unbounded); ``lower_open`` / ``upper_open``: strict.
    default : the value when not given (None: required, unless ``optional``).
    optional : may be absent (None) without a default.
    symbol : the symbol the bounds are written with in messages (``e``, ``K``).
    doc : one line for the reader.
    key : its key in model files (default: ``name``).
    record : its key in a result file's record (``to_dict``, ``describe``; default: ``name``).
    note_unit : the record also carries ``<name>_unit`` (a unit that differs between laws).
    osim : the OpenSim property it maps to ("" : none).
    quantity : model files give it as a quantity (a number or ``{value, unit, status, source}``,
        its provenance recorded); False: a bare number.
    """

    name: str
    unit: str
    slot: int | None = None
    lower: float | None = None
    upper: float | None = None
    lower_open: bool = False
    upper_open: bool = False
    default: float | None = None
    optional: bool = False
    symbol: str = ""
    doc: str = ""
    key: str = ""
    record: str = ""
    note_unit: str = ""
    osim: str = ""
    quantity: bool = True

    @property
    def file_key(self) -> str:
        """The parameter's key in model files."""
        return self.key or self.name

    @property
    def record_key(self) -> str:
        """The parameter's key in a result file's record."""
        return self.record or self.name

    @property
    def required(self) -> bool:
        return self.default is None and not self.optional

    def unit_for(self, values: dict[str, Any] | None = None) -> str:
        """The unit, with any other parameter it names replaced by that parameter's value."""
        unit = self.unit
        for name, v in (values or {}).items():
            if name in unit and isinstance(v, (int, float)):
                unit = unit.replace(name, f"{v:g}")
        return unit

    def bounds(self) -> str:
        """The bounds as a reader writes them: ``K > 0``, ``0 <= e <= 1``."""
        s = self.symbol or self.name
        if self.lower is not None and self.upper is not None:
            lo = "<" if self.lower_open else "<="
            hi = "<" if self.upper_open else "<="
            return f"{self.lower:g} {lo} {s} {hi} {self.upper:g}"
        if self.lower is not None:
            return f"{s} {'>' if self.lower_open else '>='} {self.lower:g}"
        if self.upper is not None:
            return f"{s} {'<' if self.upper_open else '<='} {self.upper:g}"
        return f"{s} finite"

    def accepts(self, value: Any) -> bool:
        """``value`` is a finite real number within the bounds."""
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
            return False
        if self.lower is not None and (value <= self.lower if self.lower_open else value < self.lower):
            return False
        return not (self.upper is not None and (value >= self.upper if self.upper_open else value > self.upper))

    def check(self, value: Any, field: str, owner: str, values: dict[str, Any] | None = None) -> float:
        """``value`` as a float, or an :class:`InputError` on ``field`` with one sentence:
        "a <owner> needs a <name> <bounds> <unit>, got <value>."."""
        if not self.accepts(value):
            unit = self.unit_for(values)
            unit = "" if unit == "1" else f" {unit}"
            what = f"{self.name} {self.bounds()}" if self.symbol else self.bounds()
            article = "an" if self.name[0] in "aeiou" else "a"
            raise InputError(field, f"a {owner} needs {article} {what}{unit}, got {value!r}.")
        return float(value)


def by_name(params: Iterable[Param]) -> dict[str, Param]:
    """The parameters of a declaration by name."""
    return {p.name: p for p in params}


def row(params: Iterable[Param], values: dict[str, Any], size: int) -> list[float]:
    """A parameter row of ``size`` floats: every declared parameter with a slot at its slot, zeros elsewhere."""
    out = [0.0] * size
    for p in params:
        if p.slot is not None:
            out[p.slot] = float(values[p.name])
    return out


def record(params: Iterable[Param], values: dict[str, Any]) -> dict[str, Any]:
    """The record of a result file: each parameter given (not None) under its record key, and
    ``<name>_unit`` where the declaration asks for it."""
    out: dict[str, Any] = {}
    for p in params:
        v = values.get(p.name)
        if v is None:
            continue
        out[p.record_key] = v
        if p.note_unit:
            out[f"{p.name}_unit"] = p.unit_for(values) if p.note_unit == "unit" else p.note_unit
    return out


def from_record(params: Iterable[Param], d: dict[str, Any]) -> dict[str, Any]:
    """The inverse of :func:`record`: name -> value of each parameter the record holds (under its
    record key, or its plain name as earlier records wrote some)."""
    out = {}
    for p in params:
        for k in (p.record_key, p.name):
            if k in d:
                out[p.name] = d[k]
                break
    return out

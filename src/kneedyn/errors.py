"""Errors raised for bad input. Each carries one plain sentence naming the field."""

from __future__ import annotations

import re


class KneedynError(Exception):
    """Base class of kneedyn's user-facing errors (the CLI prints the message and exits 2)."""


class InputError(KneedynError, ValueError):
    """A preset, model file, load or parameter that cannot be used.

    ``field`` names the offending field by its dotted path (e.g. ``ligaments.AC.stiffness``).
    """

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}")


def input_error_from(exc, default: str, quantity_paths: bool = False) -> InputError:
    """One :class:`InputError` from a pydantic ``ValidationError``: the most useful error first.

    A misspelt key also shows up as a missing one, so unknown keys are reported first, with the
    closest missing name as a hint. ``quantity_paths`` drops the ``value`` wrapper and list
    indices of preset quantities from the field path (``ligaments.AC.tibia``, not
    ``ligaments.AC.tibia.value.1``).
    """
    import difflib

    unknown = ("extra_forbidden", "unexpected_keyword_argument")
    errors = sorted(exc.errors(), key=lambda e: e["type"] not in unknown)
    err = errors[0]
    loc = [str(p) for p in err["loc"]]
    if quantity_paths:
        loc = [p for p in loc if p != "value" and not p.isdigit()]
    where = ".".join(loc) or default
    kind = err["type"]
    if kind == "value_error":
        return InputError(where, err["msg"].removeprefix("Value error, ").rstrip(".") + ".")
    if kind == "missing":
        return InputError(where, "this required field is missing.")
    if kind in unknown:
        missing = [str(e["loc"][-1]) for e in errors if e["type"] == "missing" and e["loc"][:-1] == err["loc"][:-1]]
        hint = difflib.get_close_matches(str(err["loc"][-1]), missing, n=1)
        return InputError(where, "unknown field" + (f" (did you mean {hint[0]!r}?)." if hint else " (check its spelling)."))
    return InputError(where, f"{err['msg'][0].lower()}{err['msg'][1:]} (got {err.get('input')!r}).")


def check_number(value, field: str, optional: bool = False) -> None:
    """Refuse a value that is not a real number (a str, None, a bool) with a sentence naming ``field``."""
    import numbers

    if optional and value is None:
        return
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(field, f"expected a number, got {type(value).__name__} {value!r}.")


def check_flag(value, field: str) -> None:
    """Refuse a value that is not True or False."""
    import numpy as np

    if not isinstance(value, (bool, np.bool_)):
        raise InputError(field, f"expected True or False, got {type(value).__name__} {value!r}.")


#: what an element's name may be: it names result columns (letters, digits, _ . -; a letter first)
NAME_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_.-]{0,63}")


def check_name(name, field: str) -> None:
    """Refuse a name that cannot be a column of a CSV table read back (``#`` starts a comment,
    commas and quotes split cells, a newline a row)."""
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        raise InputError(field, f"the name {name!r} must start with a letter and hold only letters, digits, '_', '.' and "
                         "'-' (it names result columns), at most 64 characters.")

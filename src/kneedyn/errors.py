"""Errors raised for bad input. Each carries one plain sentence naming the field."""

from __future__ import annotations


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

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

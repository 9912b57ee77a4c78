"""Reading input files: TOML (models, studies) and two-column numeric CSV (load tables, points)."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """A TOML file as a dict; ``what`` ("model", "study") names it in errors."""
    path = Path(path)
    if path.is_dir():
        raise InputError(str(path), f"this is a directory; give the {what} file.")
    if not path.is_file():
        raise InputError(str(path), f"the {what} file does not exist.")
    try:
        # a UTF-8 byte-order mark (some editors write one) is not TOML, but not worth refusing
        return tomllib.loads(path.read_text(encoding="utf-8").removeprefix("\ufeff"))
    except UnicodeDecodeError:
        raise InputError(str(path), f"the {what} file is not UTF-8 text (TOML files are UTF-8).") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(str(path), f"not valid TOML ({exc}).") from None


def read_two_columns(path: str | Path, what: str) -> np.ndarray:
    """Rows of two numbers from a CSV (``,`` or ``;``; a header line and ``#`` comments allowed).

    ``what`` names the columns in error messages, e.g. ``"(time, value)"``.
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(str(path), f"this is a directory; give the CSV file of {what} rows.")
    if not path.is_file():
        raise InputError(str(path), "the file does not exist.")
    try:
        text_all = path.read_text(encoding="utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError:
        raise InputError(str(path), f"the file is not UTF-8 text; give a CSV of {what} rows.") from None
    rows = []
    for lineno, line in enumerate(text_all.splitlines(), start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        parts = [p.strip() for p in text.replace(";", ",").split(",")]
        try:
            nums = [float(p) for p in parts if p != ""]
        except ValueError:
            if not rows:  # a header line
                continue
            raise InputError(f"{path}:{lineno}", f"every row after the header must hold two numbers {what}.") from None
        if len(nums) != 2:
            raise InputError(f"{path}:{lineno}", f"expected two columns {what}, found {len(nums)}.")
        rows.append(nums)
    if not rows:
        raise InputError(str(path), f"the file holds no numeric rows {what}.")
    return np.asarray(rows, dtype=np.float64)


def read_json(path: str | Path, what: str) -> Any:
    """A JSON file kneedyn wrote (``what`` names it in errors: "the sweep's study.json")."""
    import json

    path = Path(path)
    if not path.is_file():
        raise InputError(str(path), f"{what} is missing" + (" (a directory is in its place)." if path.is_dir() else "."))
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(str(path), f"{what} is damaged or empty ({exc}); rerun the command that wrote it.") from None

"""Reading two-column numeric CSV files (load tables, digitized profile points)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import InputError


def read_two_columns(path: str | Path, what: str) -> np.ndarray:
    """Rows of two numbers from a CSV (``,`` or ``;``; a header line and ``#`` comments allowed).

    ``what`` names the columns in error messages, e.g. ``"(time, value)"``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(str(path), "the file does not exist.")
    rows = []
    with path.open() as fh:
        for lineno, line in enumerate(fh, start=1):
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

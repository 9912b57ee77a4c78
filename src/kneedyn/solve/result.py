"""Simulation results: a table (one row per time station) and its metadata, plus file I/O."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import InputError, KneedynError
from .status import Status

METADATA_KEY = "kneedyn"


def column_units(ligaments: list[str]) -> dict[str, str]:
    """Unit of every result column."""
    units = {
        "time": "s", "x0": "m", "y0": "m", "alpha": "deg", "flexion": "deg", "xc": "m", "xpc": "m",
        "N": "N", "vx0": "m/s", "vy0": "m/s", "flexion_rate": "deg/s", "F_ext": "N", "M_ext": "N m",
    }
    for name in ligaments:
        units[f"F_{name}"] = "N"
        units[f"L_{name}"] = "m"
        units[f"dL_{name}"] = "m"
    units.update({"KE": "J", "U_lig": "J", "W_ext": "J", "iterations": "1"})
    return units


@dataclass
class Result:
    """Result of :func:`kneedyn.simulate`.

    ``table``: pandas DataFrame, one row per time station (units in ``metadata["units"]``; angles
    in degrees). ``metadata``: model parameters, loads, solver settings, package version, status
    and why the run stopped. ``wall_time`` [s] is kept apart so that result files are
    reproducible bit for bit.
    """

    table: pd.DataFrame
    metadata: dict[str, Any]
    wall_time: float = field(default=0.0, compare=False)

    @property
    def status(self) -> Status:
        return Status[self.metadata["status"]]

    @property
    def ok(self) -> bool:
        return self.status.ok

    @property
    def message(self) -> str:
        return self.metadata["message"]

    @property
    def ligament_names(self) -> list[str]:
        return list(self.metadata["model"]["ligaments"])

    def summary(self) -> dict[str, Any]:
        """Peak ligament and contact forces [N], end flexion [deg], stop reason (see :func:`summarize`)."""
        df = self.table
        return summarize(df["time"].to_numpy(), df["flexion"].to_numpy(), df["N"].to_numpy(),
                         {n: df[f"F_{n}"].to_numpy() for n in self.ligament_names}, self.metadata["status"],
                         self.metadata.get("turning_point"))

    def save(self, path: str | Path) -> Path:
        """Write the table and metadata to ``.csv`` (metadata as a JSON comment line) or ``.parquet``."""
        path = Path(path)
        meta = json.dumps(self.metadata, sort_keys=True, default=_json_default)
        suffix = path.suffix.lower()
        if path.parent and not path.parent.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
        if suffix == ".csv":
            with path.open("w", newline="") as fh:
                fh.write(f"# {METADATA_KEY}: {meta}\n")
                self.table.to_csv(fh, index=False, float_format="%.12g")
        elif suffix in (".parquet", ".pq"):
            import pyarrow as pa
            import pyarrow.parquet as pq

            tab = pa.Table.from_pandas(self.table, preserve_index=False)
            tab = tab.replace_schema_metadata({METADATA_KEY: meta})
            pq.write_table(tab, path)
        else:
            raise InputError("--out", f"the output file must end in .csv or .parquet, got {path.name!r}.")
        return path


def summarize(time: np.ndarray, flexion: np.ndarray, nforce: np.ndarray, ligament_forces: dict[str, np.ndarray],
              status: str, turning: dict[str, float] | None) -> dict[str, Any]:
    """The scalar outputs of one run, as tables and sweeps report them.

    ``peak_F_<NAME>`` [N] and its time ``t_peak_F_<NAME>`` [s]; ``peak_N``, ``min_N`` [N];
    ``end_time`` [s]; ``end_flexion``, ``min_flexion`` [deg]; ``turning_time`` [s] and
    ``turning_flexion`` [deg] (None without a turning point); ``reached_hyperextension`` (the run
    stopped at the flexion limit); ``contact_tension`` (N < 0 occurred); ``status``.
    """
    out: dict[str, Any] = {}
    for name, col in ligament_forces.items():
        k = int(col.argmax())
        out[f"peak_F_{name}"] = float(col[k])
        out[f"t_peak_F_{name}"] = float(time[k])
    out["peak_N"] = float(nforce.max())
    out["min_N"] = float(nforce.min())
    out["end_time"] = float(time[-1])
    out["end_flexion"] = float(flexion[-1])
    out["min_flexion"] = float(flexion.min())
    out["turning_time"] = turning["time"] if turning else None
    out["turning_flexion"] = turning["flexion"] if turning else None
    out["reached_hyperextension"] = status == "FLEXION_LIMIT"
    out["contact_tension"] = bool(nforce.min() < 0.0)
    out["status"] = status
    return out


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serializable: {type(obj)}")


def read_result(path: str | Path) -> Result:
    """Read a file written by :meth:`Result.save`."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        with path.open() as fh:
            first = fh.readline()
        prefix = f"# {METADATA_KEY}: "
        if not first.startswith(prefix):
            raise InputError(str(path), "not a kneedyn result file (no metadata line).")
        meta = json.loads(first[len(prefix):])
        table = pd.read_csv(path, comment="#")
    else:
        import pyarrow.parquet as pq

        tab = pq.read_table(path)
        raw = (tab.schema.metadata or {}).get(METADATA_KEY.encode())
        if raw is None:
            raise InputError(str(path), "not a kneedyn result file (no metadata).")
        meta = json.loads(raw)
        table = tab.to_pandas()
    return Result(table=table, metadata=meta)


class SimulationFailed(KneedynError):
    """A run stopped for a numerical or physical reason; ``result`` holds the rows computed."""

    def __init__(self, result: Result):
        self.result = result
        super().__init__(result.message)

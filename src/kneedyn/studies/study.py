"""Study files: the base model, the load, the solver, the parameters and the design.

```toml
[study]
name = "sobol-attachments"
model = { preset = "moeinzadeh1983" }        # or { file = "my_knee.toml" } (relative to this file)
chunk_size = 25                              # runs per Dask task
save_series = false                          # true: every run's full table to DIR/series/

[load]
shape = "rect"                               # rect | expsine
amplitude = 60.0                             # N
duration = 0.05                              # s
drive = "force"                              # force (the paper's push) | quadriceps (a model with a patella)

[solver]                                     # any keyword of kneedyn.simulate (same defaults)
t_end = 0.6
stop_at_turning_point = true

[design]
method = "sobol"                             # grid | sobol | morris
n = 64                                       # Saltelli base samples / Morris trajectories
seed = 1983

[parameters]
"ligaments.AC.stiffness" = { relative = 0.2 }        # base value +- 20 %
"ligaments.AC.tibia_x" = { bounds = [0.033, 0.038] } # m
"load.amplitude" = { values = [20, 60, 100] }        # grid designs

[outputs]
summaries = ["peak_F_AC", "peak_N", "turning_time"]
```
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ..errors import InputError, input_error_from
from ..tables import read_toml
from ..model.knee import KneeModel
from ..model.loads import SHAPES, LoadShape, pulse
from ..simulate import SolverSettings
from ..solve.result import known_outputs
from .parameters import base_value, with_values

#: the pulse shapes a study's [load] table may name (the registry's keys)
PULSE_SHAPES = tuple(k for k in SHAPES if k not in (LoadShape.NONE.key, LoadShape.TABLE.key))


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ModelRef(_Strict):
    preset: str | None = None
    file: str | None = None

    @model_validator(mode="after")
    def _one(self) -> "ModelRef":
        if (self.preset is None) == (self.file is None):
            raise ValueError("give the base model as { preset = \"...\" } or { file = \"...\" }")
        return self


#: the most runs a study's design may have (its table and the run list are held in memory)
MAX_RUNS = 10_000_000

#: a study's or calibration's name: it names the output folder, so no path separators
STUDY_NAME = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$"


class StudySection(_Strict):
    name: str = Field(pattern=STUDY_NAME)
    model: ModelRef = ModelRef(preset="moeinzadeh1983")
    evaluator: Literal["knee", "ishigami"] = "knee"
    chunk_size: int = 25
    save_series: bool = False


class LoadSection(_Strict):
    shape: Literal[PULSE_SHAPES] = LoadShape.RECT.key  # type: ignore[valid-type]
    amplitude: float = 60.0
    duration: float = 0.05
    decay: float = 4.73
    drive: Literal["force", "quadriceps"] = "force"  #: the paper's push on the tibia, or the quadriceps (a patella)


def pulse_from(load: dict[str, Any]):
    """The force pulse a ``[load]`` table (or a load dict changed by a sweep) describes."""
    return pulse(load["shape"], load["amplitude"], load["duration"], decay=load.get("decay", 4.73))


def drive_keywords(model: KneeModel, load: dict[str, Any]) -> dict[str, Any]:
    """The keywords of :func:`kneedyn.simulate` that apply a ``[load]``: the external force, or
    (``drive = "quadriceps"``) the model's quadriceps."""
    if load.get("drive", "force") == "quadriceps":
        return {"loads": (model.quadriceps(pulse_from(load)),)}
    return {"force": pulse_from(load)}


class DesignSection(_Strict):
    method: Literal["grid", "sobol", "morris"] = "grid"
    n: int = 64
    seed: int = 1983
    calc_second_order: bool = False
    levels: int = 4


class ParamSpec(_Strict):
    values: list[float] | None = None
    bounds: tuple[float, float] | None = None
    relative: float | None = None
    delta: float | None = None

    @model_validator(mode="after")
    def _one(self) -> "ParamSpec":
        given = [k for k in ("values", "bounds", "relative", "delta") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of values, bounds, relative, delta")
        return self


class OutputSection(_Strict):
    summaries: list[str] = ["peak_F_AC", "peak_F_PC", "peak_F_LC", "peak_F_MC", "peak_N", "turning_time",
                            "turning_flexion", "end_flexion", "reached_hyperextension"]


class StudySpec(_Strict):
    study: StudySection
    load: LoadSection = LoadSection()
    solver: SolverSettings = SolverSettings()
    design: DesignSection = DesignSection()
    parameters: dict[str, ParamSpec]
    outputs: OutputSection = OutputSection()


class Study:
    """A validated study: spec, base model, parameter bounds and the design matrix."""

    def __init__(self, spec: StudySpec, base_dir: Path, dt_given: bool = True, integrator_given: bool = True):
        self.spec = spec
        self.base_dir = base_dir
        if spec.study.chunk_size < 1:
            raise InputError("study.chunk_size", "must be >= 1.")
        if not spec.parameters:
            raise InputError("parameters", "a study needs at least one parameter to vary.")
        self.model = self._base_model() if spec.study.evaluator == "knee" else None
        if self.model is not None and self.model.recommended_dt and not dt_given:
            # the model's own step (a preset's [solver] dt) unless the study sets one
            import dataclasses

            self.spec = spec = spec.model_copy(update={"solver": dataclasses.replace(spec.solver, dt=self.model.recommended_dt)})
        if self.model is not None and self.model.recommended_integrator and not integrator_given:
            # the model's own integrator (a preset's [solver] integrator, rho_inf) unless the study sets one
            import dataclasses

            rho = self.model.recommended_rho_inf if self.model.recommended_integrator == "generalized-alpha" else None
            self.spec = spec = spec.model_copy(update={"solver": dataclasses.replace(
                spec.solver, integrator=self.model.recommended_integrator, rho_inf=rho)})
        self.load = spec.load.model_dump()
        self.names = list(spec.parameters)
        self.bounds = {p: self._bounds(p, ps) for p, ps in spec.parameters.items()} if spec.design.method != "grid" else {}
        self._check_outputs()
        self.design = self._design()

    # -- construction --------------------------------------------------------------
    @classmethod
    def from_file(cls, path: str | Path) -> "Study":
        return cls.from_dict(read_toml(path, "study"), Path(path).parent)

    @classmethod
    def from_dict(cls, data: dict[str, Any], base_dir: Path = Path(".")) -> "Study":
        try:
            spec = StudySpec.model_validate(data)
        except ValidationError as exc:
            raise input_error_from(exc, "study") from None
        solver = data.get("solver")
        given = set(solver) if isinstance(solver, dict) else set()
        return cls(spec, base_dir, dt_given="dt" in given, integrator_given="integrator" in given)

    def _base_model(self) -> KneeModel:
        return self._base_model_from(self.spec.study.model, self.base_dir)

    @staticmethod
    def _base_model_from(ref: ModelRef, base_dir: Path) -> KneeModel:
        """The preset or model file a study or calibration names (files relative to ``base_dir``)."""
        from ..presets import load_model, load_preset

        if ref.preset is not None:
            return load_preset(ref.preset)
        p = Path(ref.file)
        return load_model(p if p.is_absolute() else base_dir / p)

    def _bounds(self, path: str, ps: ParamSpec) -> tuple[float, float]:
        if ps.values is not None:
            raise InputError(f"parameters.{path}", f"a {self.spec.design.method} design needs bounds, relative or delta, not values.")
        if ps.bounds is not None:
            lo, hi = ps.bounds
        else:
            base = self._base(path)
            half = abs(base) * ps.relative if ps.relative is not None else ps.delta
            lo, hi = base - half, base + half
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InputError(f"parameters.{path}", f"the bounds must satisfy lower < upper, got [{lo}, {hi}] "
                             "(a relative range of a zero base value is empty: give bounds or delta).")
        return float(lo), float(hi)

    def _base(self, path: str) -> float:
        if self.model is None:
            raise InputError(f"parameters.{path}", "the ishigami evaluator needs bounds.")
        try:
            return base_value(self.model, self.load, path)
        except InputError as exc:
            raise InputError(f"parameters.{path}", str(exc).split(": ", 1)[-1]) from None

    def _check_outputs(self) -> None:
        if self.spec.study.evaluator == "ishigami":
            if len(self.names) != 3:
                raise InputError("parameters", f"the ishigami test function takes three parameters (x1, x2, x3), got "
                                 f"{len(self.names)}.")
            return
        for p in self.names:
            self._base(p)
        if self.load.get("drive") == "quadriceps" and self.model.patella is None:
            raise InputError("load.drive", f"the model {self.model.name!r} has no patella, so no quadriceps to drive; "
                             "use a model with one (knee-with-patella) or drive = \"force\".")
        known = set(known_outputs([l.name for l in self.model.ligaments], patella=self.model.patella is not None))
        for out in self.spec.outputs.summaries:
            if out not in known:
                raise InputError("outputs.summaries", f"unknown output {out!r}; choose from {', '.join(sorted(known))}.")

    def expected_runs(self) -> int:
        """The design's size, before it is drawn (a design too large for memory is refused)."""
        d, k = self.spec.design, len(self.spec.parameters)
        if d.method == "grid":
            return math.prod(len(ps.values or ()) for ps in self.spec.parameters.values())
        if d.method == "sobol":
            return d.n * (2 * k + 2 if d.calc_second_order else k + 2)
        return d.n * (k + 1)

    def _design(self) -> np.ndarray:
        d = self.spec.design
        if self.expected_runs() > MAX_RUNS:
            raise InputError("design", f"the design has {self.expected_runs():,} runs; at most {MAX_RUNS:,} fit in one study "
                             "(fewer values per parameter, or a smaller n).")
        if d.method != "grid":
            from ..extras import require

            require("SALib")
        if d.method == "grid":
            axes = []
            for p, ps in self.spec.parameters.items():
                if ps.values is None:
                    raise InputError(f"parameters.{p}", "a grid design needs a list of values.")
                if not ps.values:
                    raise InputError(f"parameters.{p}.values", "the list of values is empty: the study would have no runs.")
                axes.append(ps.values)
            return np.array(list(itertools.product(*axes)), dtype=float)
        if d.n < 1:
            raise InputError("design.n", f"the base sample size must be >= 1, got {d.n}: the study would have no runs.")
        problem = self.problem()
        if d.method == "sobol":
            from SALib.sample import sobol

            return sobol.sample(problem, d.n, calc_second_order=d.calc_second_order, seed=d.seed)
        from SALib.sample import morris

        return morris.sample(problem, d.n, num_levels=d.levels, seed=d.seed)

    # -- use -------------------------------------------------------------------------
    def problem(self) -> dict[str, Any]:
        """The SALib problem dictionary."""
        return {"num_vars": len(self.names), "names": self.names, "bounds": [list(self.bounds[n]) for n in self.names]}

    @property
    def n_runs(self) -> int:
        return int(self.design.shape[0])

    def design_frame(self) -> pd.DataFrame:
        df = pd.DataFrame(self.design, columns=self.names)
        df.insert(0, "run_id", np.arange(self.n_runs, dtype=np.int64))
        return df

    def to_json(self) -> str:
        return json.dumps(self.spec.model_dump(mode="json"), sort_keys=True)

    def fingerprint(self) -> str:
        """Hash of the spec, the base model and the design: a resumed sweep must match it."""
        h = hashlib.sha256(self.to_json().encode())
        if self.model is not None:
            h.update(json.dumps(self.model.to_dict(), sort_keys=True, default=str).encode())
        h.update(np.ascontiguousarray(self.design).tobytes())
        return h.hexdigest()[:16]

    def case(self, values: np.ndarray) -> tuple[KneeModel, dict[str, Any]]:
        """Model and load spec for one design row."""
        return with_values(self.model, self.load, self.names, values)

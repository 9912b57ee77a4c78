"""Calibration: fit model parameters to target outputs by bounded least squares.

A calibration file names the base model, the parameters to fit (dotted paths, bounds, optional
start), and targets: an output of :func:`kneedyn.solve.result.summarize` for a load case, with
the value it should take. SciPy's ``least_squares`` (trust-region reflective, bounded) minimises
the scaled residuals (output - value) / scale. Finite-difference steps are a fraction of each
parameter's bound width (``diff_step``) so that time-quantized outputs (a turning time moves in
steps of dt) still give a usable slope. Outputs such as the turning time are rough functions of
the parameters (the tibia's rocking shifts the least-flexion point from one oscillation to the
next), so the fit is multi-start: a scrambled Sobol sample of ``n_starts`` points over the
bounds (plus the base values) is evaluated, and least squares runs from the best ``n_local``.

```toml
[calibration]
name = "fig6-labels"
model = { preset = "moeinzadeh1983" }

[solver]
t_end = 0.6
stop_at_turning_point = true

[parameters]
"tibia.mass" = { bounds = [1.5, 4.0] }
"tibia.inertia" = { bounds = [0.02, 0.06] }

[[targets]]
load = { shape = "rect", amplitude = 60.0, duration = 0.05 }
output = "turning_time"
value = 0.232          # s, the paper's Fig. 6 label
scale = 0.001          # residual unit: 1 ms
```
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ..errors import InputError, input_error_from
from ..simulate import SolverSettings, integrate
from ..solve.result import known_outputs
from ..tables import read_toml
from .parameters import base_value, with_values
from .study import STUDY_NAME, LoadSection, ModelRef, pulse_from


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class CalibrationSection(_Strict):
    name: str = Field(pattern=STUDY_NAME)
    model: ModelRef = ModelRef(preset="moeinzadeh1983")
    diff_step: float = Field(0.01, gt=0.0, lt=1.0, allow_inf_nan=False)
    max_evaluations: int = Field(200, ge=1)
    n_starts: int = Field(16, ge=1)
    n_local: int = Field(3, ge=1)
    seed: int = 1983


class FitParam(_Strict):
    bounds: tuple[float, float]
    start: float | None = None

    @model_validator(mode="after")
    def _start_within(self):
        lo, hi = self.bounds
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"bounds must be two finite numbers [lower, upper] with lower < upper, got {list(self.bounds)}")
        if self.start is not None and not (math.isfinite(self.start) and lo <= self.start <= hi):
            raise ValueError(f"the start value {self.start} is outside its bounds {list(self.bounds)}")
        return self


class Target(_Strict):
    load: LoadSection = LoadSection()
    output: str
    value: float = Field(allow_inf_nan=False)
    scale: float = Field(1.0, gt=0.0, allow_inf_nan=False)
    weight: float = Field(1.0, gt=0.0, allow_inf_nan=False)


class CalibrationSpec(_Strict):
    calibration: CalibrationSection
    solver: SolverSettings = SolverSettings()
    parameters: dict[str, FitParam]
    targets: list[Target]


def load_calibration(path: str | Path) -> tuple[CalibrationSpec, Path]:
    data = read_toml(path, "calibration")
    try:
        spec = CalibrationSpec.model_validate(data)
    except ValidationError as exc:
        raise input_error_from(exc, "calibration") from None
    return spec, Path(path).parent


def calibrate(spec: CalibrationSpec, base_dir: Path = Path(".")) -> dict[str, Any]:
    """Fit the parameters; returns the fitted values, each target's value and the residuals."""
    from scipy.optimize import least_squares

    from .study import Study

    model = Study._base_model_from(spec.calibration.model, base_dir)
    names = list(spec.parameters)
    if not names:
        raise InputError("parameters", "a calibration needs at least one parameter.")
    if not spec.targets:
        raise InputError("targets", "a calibration needs at least one target.")
    known = set(known_outputs([l.name for l in model.ligaments]))
    for k, t in enumerate(spec.targets):
        if t.output not in known:
            raise InputError(f"targets.{k}.output", f"unknown output {t.output!r}; choose from {', '.join(sorted(known))}.")
        if not (t.scale > 0 and t.weight > 0):
            raise InputError(f"targets.{k}", "scale and weight must be > 0.")
    lo = np.array([spec.parameters[n].bounds[0] for n in names])
    hi = np.array([spec.parameters[n].bounds[1] for n in names])
    if np.any(lo >= hi):
        raise InputError("parameters", "every parameter needs bounds [lower, upper] with lower < upper.")
    empty: dict[str, Any] = {}
    x0 = np.array([spec.parameters[n].start if spec.parameters[n].start is not None else
                   min(max(base_value(model, empty, n), lo[i]), hi[i]) for i, n in enumerate(names)])
    history: list[dict[str, Any]] = []

    def outputs(x: np.ndarray) -> list[float]:
        m, _ = with_values(model, empty, names, x)
        vals = []
        for t in spec.targets:
            raw = integrate(m, pulse_from(t.load.model_dump()), settings=spec.solver)
            s = raw.summary()
            v = s[t.output]
            vals.append(float(v) if v is not None else math.nan)
        return vals

    def residuals(x: np.ndarray) -> np.ndarray:
        vals = outputs(x)
        r = np.array([(v - t.value) / t.scale * t.weight if math.isfinite(v) else 1e6 for v, t in zip(vals, spec.targets)])
        history.append({"x": x.tolist(), "cost": float(0.5 * r @ r)})
        return r

    from scipy.stats import qmc

    c = spec.calibration
    sample = qmc.scale(qmc.Sobol(len(names), scramble=True, seed=c.seed).random(max(c.n_starts, 1)), lo, hi)
    candidates = [x0, *sample]
    costs = [float(0.5 * np.sum(residuals(x) ** 2)) for x in candidates]
    order = np.argsort(costs, kind="stable")[: max(c.n_local, 1)]
    local = []
    for k in order:
        start = candidates[int(k)]
        step = c.diff_step * (hi - lo) / np.maximum(np.abs(start), 1e-12)
        local.append(least_squares(residuals, start, bounds=(lo, hi), diff_step=step, x_scale=hi - lo,
                                   max_nfev=c.max_evaluations))
    sol = min(local, key=lambda r: r.cost)
    final = outputs(sol.x)
    return {
        "name": spec.calibration.name,
        "parameters": {n: {"start": float(x0[i]), "fitted": float(sol.x[i]), "bounds": [float(lo[i]), float(hi[i])]}
                       for i, n in enumerate(names)},
        "targets": [{"load": t.load.model_dump(), "output": t.output, "target": t.value, "fitted": v,
                     "residual_scaled": (v - t.value) / t.scale} for t, v in zip(spec.targets, final)],
        "cost": float(sol.cost), "evaluations": len(history), "message": str(sol.message),
        "local_minima": [{"x": r.x.tolist(), "cost": float(r.cost)} for r in local],
        "history": history,
    }

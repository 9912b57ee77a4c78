"""Time one 0.5 s paper case (rectangular 60 N, 0.05 s, dt = 1e-4 s: 5,000 steps); print JSON.

Also, when the installation has error-controlled steps (``SolverSettings(adaptive=True)``), the
adaptive kernel on two cases run to the turning point: the paper knee under rect 60 N and the
compliant knee under rect 180 N (``adaptive_kernel_ms``; their rows and Newton iterations too).

Uses only what every kneedyn version since 0.1.0 has (``kneedyn.simulate.integrate`` and its
``wall``, the compiled stepper's own time), so that ``benchmarks/run.py`` can run it in this
checkout and in a baseline installation side by side.

    python benchmarks/kernel.py [--repeat 30]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import kneedyn
from kneedyn.simulate import SolverSettings, integrate


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=30)
    args = ap.parse_args()
    model = kneedyn.load_preset("moeinzadeh1983")
    pulse = kneedyn.RectangularPulse(60.0, 0.05)
    settings = SolverSettings(t_end=0.5)
    integrate(model, pulse, settings=settings)  # warm-up: compile or load the cache
    kneedyn.simulate(model, force=pulse, t_end=0.5)
    kernel, total, full = [], [], []
    for _ in range(args.repeat):
        t = time.perf_counter()
        raw = integrate(model, pulse, settings=settings)
        total.append(time.perf_counter() - t)
        kernel.append(raw.wall)
        t = time.perf_counter()
        kneedyn.simulate(model, force=pulse, t_end=0.5)
        full.append(time.perf_counter() - t)
    print(json.dumps({
        "version": kneedyn.__version__, "file": kneedyn.__file__, "steps": raw.rows - 1,
        "newton_iterations": int(raw.IT.sum()),
        "kernel_ms": statistics.median(kernel) * 1e3, "kernel_ms_min": min(kernel) * 1e3,
        "integrate_ms": statistics.median(total) * 1e3, "simulate_ms": statistics.median(full) * 1e3,
        "adaptive": adaptive_kernels(args.repeat),
        "generalized_alpha": generalized_alpha_kernel(args.repeat),
    }))


def generalized_alpha_kernel(repeat: int) -> dict:
    """The same case under the generalized-alpha integrator (rho_inf = 0.9), interleaved with the
    paper's rule so that both see the same machine: the median kernel times [ms] and the Newton
    iterations; {} when this installation has no such integrator."""
    model, pulse = kneedyn.load_preset("moeinzadeh1983"), kneedyn.RectangularPulse(60.0, 0.05)
    try:
        ga = SolverSettings(t_end=0.5, integrator="generalized-alpha", rho_inf=0.9)
    except TypeError:  # an older baseline
        return {}
    nm = SolverSettings(t_end=0.5)
    raw = integrate(model, pulse, settings=ga)  # warm-up
    walls: dict = {"newmark": [], "generalized-alpha": []}
    for _ in range(repeat):
        for name, settings in (("newmark", nm), ("generalized-alpha", ga)):
            walls[name].append(integrate(model, pulse, settings=settings).wall)
    return {"kernel_ms": {k: statistics.median(v) * 1e3 for k, v in walls.items()},
            "newton_iterations": int(raw.IT.sum())}


#: the adaptive cases: (preset, pulse amplitude [N]); a 0.05 s rectangular pulse, to the turning point
ADAPTIVE_CASES = {"rect 60 N": ("moeinzadeh1983", 60.0), "compliant rect 180 N": ("moeinzadeh1983-compliant", 180.0)}


def adaptive_kernels(repeat: int) -> dict:
    """The adaptive kernel's median time [ms], rows and Newton iterations per case; {} when this
    installation has no error-controlled steps or not the presets."""
    try:
        settings = SolverSettings(t_end=0.6, stop_at_turning_point=True, adaptive=True)
        models = {name: (kneedyn.load_preset(p), kneedyn.RectangularPulse(f, 0.05)) for name, (p, f) in ADAPTIVE_CASES.items()}
    except Exception:  # noqa: BLE001 - an older baseline
        return {}
    out = {}
    for name, (model, pulse) in models.items():
        raw = integrate(model, pulse, settings=settings)  # warm-up
        walls = [integrate(model, pulse, settings=settings).wall for _ in range(repeat)]
        out[name] = {"kernel_ms": statistics.median(walls) * 1e3, "rows": raw.rows,
                     "newton_iterations": int(raw.IT.sum())}
    return out


if __name__ == "__main__":
    main()

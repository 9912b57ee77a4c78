"""Time one 0.5 s paper case (rectangular 60 N, 0.05 s, dt = 1e-4 s: 5,000 steps); print JSON.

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
    }))


if __name__ == "__main__":
    main()

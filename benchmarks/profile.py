"""Where the time of one run goes: prints figures, asserts nothing.

    .venv/bin/python benchmarks/profile.py

The 0.5 s paper case (rectangular 60 N, 0.05 s, dt = 1e-4 s: 5,000 steps): the kernel per step
and per Newton iteration; the 6 x 6 elimination and the Newton matrix timed alone in a compiled
loop (pure array work, which a standalone loop times faithfully; the assembly is inlined into
the stepper and is the remainder); then the Python work around the kernel (the element tables,
the result table, the summary, the stiffness check).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

import kneedyn
from kneedyn._jit import jit
from kneedyn.model.assembly import assemble, borrowed, new_run_state
from kneedyn.simulate import SolverSettings, integrate
from kneedyn.solve.newmark import _newton_matrix, solve_dense


@jit
def _time_matrix_and_solve(S, Z, V, A, mags, reps, do_solve):
    S = borrowed(S)
    n = Z.shape[1]
    nq = S.nq
    nf = S.fe_law.shape[0]
    res = np.zeros(n)
    jac = np.zeros((n, n))
    base = np.zeros((n, n))
    C = np.zeros((n, nq))
    Q = np.zeros(nq)
    cs = np.zeros((nq // 3, 2))
    f = np.zeros(nf)
    L = np.zeros(nf)
    R = np.zeros(nf)
    dz = np.zeros(n)
    assemble(S, new_run_state(S), Z[0], V[0], A[0], mags, res, base, C, Q, cs, f, L, R)
    rhs = res.copy()
    acc = 0.0
    for _ in range(reps):
        for k in range(Z.shape[0]):
            for i in range(n):
                res[i] = rhs[i]
                for j in range(n):
                    jac[i, j] = base[i, j]
            _newton_matrix(S, jac, 4e8, 4e4, C)
            if do_solve:
                solve_dense(jac, res, dz)
            acc += jac[0, 0] + dz[0]
    return acc


def per_call(fn, calls, repeat=7):
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times) / calls * 1e9  # ns


def main() -> None:
    model = kneedyn.load_preset("moeinzadeh1983")
    pulse = kneedyn.RectangularPulse(60.0, 0.05)
    settings = SolverSettings(t_end=0.5)
    raw = integrate(model, pulse, settings=settings)
    kernel = statistics.median([integrate(model, pulse, settings=settings).wall for _ in range(30)])
    S = raw.system
    Z = np.ascontiguousarray(raw.Z)
    V = np.ascontiguousarray(raw.V)
    A = np.zeros_like(V)
    mags = np.array([60.0, 0.0])
    steps, its = raw.rows - 1, int(raw.IT.sum())
    reps = 4
    calls = reps * Z.shape[0]
    t_mat = per_call(lambda: _time_matrix_and_solve(S, Z, V, A, mags, reps, False), calls)
    t_sol = per_call(lambda: _time_matrix_and_solve(S, Z, V, A, mags, reps, True), calls) - t_mat

    def py(fn, repeat=30):
        fn()
        return statistics.median([(lambda t: (fn(), time.perf_counter() - t)[1])(time.perf_counter()) for _ in range(repeat)])

    t_build = py(lambda: model.elements((kneedyn.BodyLoad("F_ext", pulse),)))
    t_table = py(raw.table)
    t_summary = py(raw.summary)
    t_stiff = py(raw.stiffness_check)
    t_sim = py(lambda: kneedyn.simulate(model, force=pulse, t_end=0.5))
    per_step = kernel / steps * 1e9
    print(f"one 0.5 s paper case: {steps} steps, {its} Newton iterations ({its / steps:.2f} per step)")
    print(f"  kernel {kernel * 1e3:.2f} ms = {per_step:.0f} ns per step, {kernel / its * 1e9:.0f} ns per Newton iteration")
    print(f"  of one Newton iteration: the 6 x 6 elimination {t_sol:.0f} ns, the Newton matrix K + 4/h^2 M {t_mat:.0f} ns "
          f"(timed alone); the rest, about {kernel / its * 1e9 - t_sol - t_mat:.0f} ns, is the assembly of residual and "
          "tangent with the predictor, the convergence test and the step's outputs")
    print("  around the kernel (Python):")
    print(f"    element tables (model.elements)       {t_build * 1e3:6.3f} ms")
    print(f"    result table (RawRun.table)           {t_table * 1e3:6.3f} ms")
    print(f"    summary (RawRun.summary)              {t_summary * 1e3:6.3f} ms")
    print(f"    stiffness check                       {t_stiff * 1e3:6.3f} ms")
    print(f"    simulate() in all                     {t_sim * 1e3:6.3f} ms")


if __name__ == "__main__":
    main()

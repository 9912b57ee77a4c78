"""Where a sweep's CPU goes (issue 14): prints figures, asserts nothing.

    .venv/bin/python benchmarks/sweep_cpu.py              # 10,000 runs of the shipped Sobol study
    .venv/bin/python benchmarks/sweep_cpu.py --runs 4000

1. one thread, no Dask: the CPU per run of the study's chunks, three ways: the compiled batch
   alone (``integrate_batch`` on prepared tables), the set-up alone (parameters -> model ->
   element tables -> Newton floors) and the whole chunk (``run_chunk``: set-up, batch, rows);
2. two processes, no Dask, each running the same chunks at once: does the machine give two
   compiled loops the CPU speed of one?
3. ``run_sweep`` on the default local cluster (two threads of this process): its wall time,
   the process's CPU, and each thread's CPU (the two worker threads, the main thread that
   samples the design, starts the cluster and writes the part files, Dask's event loop), read
   at the last chunk. Part 1 takes the least of three interleaved rounds of each measurement.

The sweep is CPU-bound when the process's CPU is close to wall x cores; its steady efficiency
is then at most (batch CPU per run) / (all CPU per run).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from pathlib import Path

import numpy as np
import psutil

ROOT = Path(__file__).resolve().parents[1]
CHUNK = 100


def study_text(runs: int) -> str:
    text = (ROOT / "examples" / "sobol_attachments.toml").read_text()
    return text.replace("n = 256 ", f"n = {max(1, runs // 10)} ")


def chunks_cpu(runs: int, start_at: float | None = None) -> dict[str, float]:
    """CPU per run [ms] of 20 chunks in this thread: batch alone, set-up alone, whole chunk."""
    from kneedyn.simulate import integrate_batch
    from kneedyn.studies.study import Study
    from kneedyn.studies.sweep import RunSpec, prepare_run, run_chunk

    study = Study.from_dict(tomllib.loads(study_text(runs)))
    rs = RunSpec(study.model, study.load, tuple(study.names), study.spec.solver, study.spec.study.evaluator,
                 tuple(study.spec.outputs.summaries), None)
    ids = [np.arange(k * CHUNK, (k + 1) * CHUNK) for k in range(min(20, study.n_runs // CHUNK))]
    n = CHUNK * len(ids)

    def setup(i):  # the batch's set-up of each run (every run of the study can be set up)
        return [prepare_run(rs, v)[1] for v in study.design[i]]

    run_chunk(rs, ids[0], study.design[ids[0]])  # the compiled code loaded
    prepared = [setup(i) for i in ids]
    if start_at is not None:
        time.sleep(max(0.0, start_at - time.time()))
    best = {"chunk": np.inf, "batch": np.inf, "setup": np.inf}
    for _ in range(3):  # interleaved rounds, the least of each: this machine's speed drifts
        c = time.process_time()
        for i in ids:
            run_chunk(rs, i, study.design[i])
        best["chunk"] = min(best["chunk"], time.process_time() - c)
        c = time.process_time()
        for p in prepared:
            integrate_batch(p, rs.solver)
        best["batch"] = min(best["batch"], time.process_time() - c)
        c = time.process_time()
        for i in ids:
            setup(i)
        best["setup"] = min(best["setup"], time.process_time() - c)
    return {k: v / n * 1e3 for k, v in best.items()}


def sweep_cpu(runs: int) -> dict:
    """``run_sweep`` on the default local cluster (threads): wall, process CPU, CPU per thread."""
    from kneedyn.studies.study import Study
    from kneedyn.studies.sweep import run_sweep

    snap: dict = {}
    before = {t.id: t.user_time + t.system_time for t in psutil.Process().threads()}  # this thread's earlier work
    c0, t0 = time.process_time(), time.perf_counter()
    study = Study.from_dict(tomllib.loads(study_text(runs)))

    def progress(done, failed, total):
        if done == total:
            names = {t.native_id: t.name for t in threading.enumerate()}
            snap["threads"] = sorted(((names.get(t.id, str(t.id)), t.user_time + t.system_time - before.get(t.id, 0.0))
                                      for t in psutil.Process().threads()), key=lambda x: -x[1])
            snap["wall"], snap["cpu"] = time.perf_counter() - t0, time.process_time() - c0

    with tempfile.TemporaryDirectory() as tmp:
        run_sweep(study, Path(tmp) / "out", workers=2, progress=progress)
    snap["runs"] = study.n_runs
    return snap


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=10000)
    ap.add_argument("--chunks-at", type=float, default=None, help=argparse.SUPPRESS)  # a child of part 2
    args = ap.parse_args()
    if args.chunks_at is not None:
        f = chunks_cpu(args.runs, args.chunks_at)
        print(f"{f['chunk']:.3f}")
        return
    f = chunks_cpu(args.runs)
    print(f"1. one thread, no Dask, CPU per run: batch {f['batch']:.2f} ms, set-up {f['setup']:.2f} ms, "
          f"whole chunk {f['chunk']:.2f} ms")
    at = time.time() + 8.0
    cmd = [sys.executable, "-W", "ignore", __file__, "--runs", str(args.runs), "--chunks-at", str(at)]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(2)]
    pair = [float(p.communicate()[0].split()[-1]) for p in procs]
    print(f"2. two processes at once, no Dask: whole chunk {pair[0]:.2f} and {pair[1]:.2f} ms CPU per run "
          f"(one alone: {f['chunk']:.2f} ms)")
    s = sweep_cpu(args.runs)
    n = s["runs"]
    print(f"3. run_sweep, 2 threads, {n} runs: {s['wall']:.2f} s wall to the last part, {s['cpu']:.2f} s CPU "
          f"({s['cpu'] / (2 * s['wall']):.0%} of two cores), {s['cpu'] / n * 1e3:.2f} ms per run")
    for name, cpu in s["threads"][:5]:
        print(f"   {cpu:6.2f} s  {cpu / n * 1e3:.3f} ms per run of the sweep  {name}")
    workers = sum(cpu for name, cpu in s["threads"] if "Dask-Default-Threads" in name)
    print(f"   the worker threads together: {workers / n * 1e3:.2f} ms per run (one thread alone, part 1: {f['chunk']:.2f} ms)")
    print(f"   efficiency at most batch / all CPU per run (the start-up's CPU included: use 10,000 runs or more) = "
          f"{f['batch']:.2f} / {s['cpu'] / n * 1e3:.2f} = "
          f"{f['batch'] / (s['cpu'] / n * 1e3):.2f}")
    print(f"kneedyn at {ROOT}, {os.cpu_count()} cores")


if __name__ == "__main__":
    main()

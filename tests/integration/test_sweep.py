"""Sweeps on a real Dask LocalCluster on loopback: completion, worker loss, resume, SALib."""

import os
import signal
import tomllib
from pathlib import Path

import numpy as np
import pytest
from dask.distributed import Client, LocalCluster

import kneedyn
from kneedyn.errors import InputError
from kneedyn.studies.sensitivity import analyze
from kneedyn.studies.study import Study
from kneedyn.studies.sweep import read_runs, run_sweep

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def grid_study(**over):
    d = {
        "study": {"name": "grid", "chunk_size": 4},
        "load": {"shape": "rect", "amplitude": 60.0, "duration": 0.05},
        "solver": {"t_end": 0.3, "stop_at_turning_point": True},
        "design": {"method": "grid"},
        "parameters": {"load.amplitude": {"values": [20.0, 60.0, 100.0, 140.0]},
                       "ligaments.AC.stiffness": {"values": [24e6, 30e6, 36e6]}},
        "outputs": {"summaries": ["peak_F_AC", "peak_N", "turning_time", "reached_hyperextension"]},
    }
    for k, v in over.items():
        d[k] = {**d.get(k, {}), **v}
    return Study.from_dict(d)


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1") as c:
        yield c


def test_small_grid_sweep_completes_and_matches_simulate(tmp_path, cluster):
    study = grid_study()
    stats = run_sweep(study, tmp_path, scheduler=cluster.scheduler_address)
    runs = read_runs(tmp_path)
    assert stats.computed_runs == 12 and len(runs) == 12 and runs["ok"].all()
    assert list(runs["run_id"]) == list(range(12))
    row = runs[(runs["load.amplitude"] == 60.0) & (runs["ligaments.AC.stiffness"] == 30e6)].iloc[0]
    direct = kneedyn.simulate(kneedyn.load_preset("moeinzadeh1983"), force=kneedyn.RectangularPulse(60.0, 0.05),
                              t_end=0.3, stop_at_turning_point=True).summary()
    assert row["peak_F_AC"] == direct["peak_F_AC"]  # bit for bit
    assert row["turning_time"] == direct["turning_time"]
    from kneedyn.solve.result import read_metadata

    meta = read_metadata(next((tmp_path / "runs").glob("part-*.parquet")))
    assert meta["version"] == kneedyn.__version__ and meta["base_model"]["ligaments"]["AC"]["stiffness_N_per_m2"] == 30e6
    assert meta["study"]["solver"]["dt"] == 1e-4 and meta["fingerprint"] == study.fingerprint()
    assert meta["units"]["ligaments.AC.stiffness"] == "N/m^2" and meta["units"]["load.amplitude"] == "N"
    assert meta["units"]["peak_F_AC"] == "N" and meta["units"]["turning_time"] == "s"
    assert set(runs.columns) <= set(meta["units"])
    # a larger ACL stiffness carries more force at the same load
    a = runs[runs["load.amplitude"] == 60.0].sort_values("ligaments.AC.stiffness")["peak_F_AC"].to_numpy()
    assert a[0] < a[1] < a[2]


def test_killing_a_worker_loses_and_duplicates_no_row(tmp_path, cluster):
    study = grid_study(study={"chunk_size": 1})
    killed = []

    def kill_one(done, failed, total):
        if done >= 2 and not killed:
            with Client(cluster.scheduler_address) as c:
                pids = c.run(os.getpid)
            pid = sorted(pids.values())[0]
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    run_sweep(study, tmp_path, scheduler=cluster.scheduler_address, progress=kill_one)
    assert killed
    runs = read_runs(tmp_path)
    assert sorted(runs["run_id"]) == list(range(study.n_runs))
    assert runs["run_id"].is_unique and runs["ok"].all()


def test_resume_computes_only_the_missing_runs(tmp_path, cluster):
    study = grid_study(study={"chunk_size": 2})

    def stop_after_two(done, failed, total):
        if done >= 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(study, tmp_path, scheduler=cluster.scheduler_address, progress=stop_after_two)
    parts = {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").glob("part-*.parquet")}
    done = len(read_runs(tmp_path))
    assert 4 <= done < study.n_runs
    with pytest.raises(InputError, match="already holds a sweep"):
        run_sweep(study, tmp_path, scheduler=cluster.scheduler_address)
    stats = run_sweep(study, tmp_path, scheduler=cluster.scheduler_address, resume=True)
    assert stats.skipped_runs == done and stats.computed_runs == study.n_runs - done
    for p, mtime in parts.items():
        assert p.stat().st_mtime_ns == mtime  # nothing recomputed
    assert sorted(read_runs(tmp_path)["run_id"]) == list(range(study.n_runs))
    again = run_sweep(study, tmp_path, scheduler=cluster.scheduler_address, resume=True)
    assert again.computed_runs == 0


def test_failed_runs_are_recorded_and_the_sweep_goes_on(tmp_path, cluster):
    study = grid_study(parameters={"tibia.mass": {"values": [2.2, -1.0]}, "load.amplitude": {"values": [60.0]},
                                   "ligaments.AC.stiffness": {"values": [30e6]}})
    stats = run_sweep(study, tmp_path, scheduler=cluster.scheduler_address)
    runs = read_runs(tmp_path)
    assert stats.failed_runs == 1 and len(runs) == 2
    bad = runs[~runs["ok"]].iloc[0]
    assert bad["status"] == "INPUT_ERROR" and "tibia.mass" in bad["error"]
    assert np.isnan(bad["peak_F_AC"])


def test_salib_plumbing_on_the_ishigami_function(tmp_path, cluster):
    """Known Sobol indices (Ishigami a = 7, b = 0.1) through design -> Dask -> Parquet -> SALib."""
    pi = float(np.pi)
    study = Study.from_dict({
        "study": {"name": "ishigami", "evaluator": "ishigami", "chunk_size": 512},
        "design": {"method": "sobol", "n": 1024, "seed": 7},
        "parameters": {f"x{i}": {"bounds": [-pi, pi]} for i in (1, 2, 3)},
    })
    run_sweep(study, tmp_path, scheduler=cluster.scheduler_address)
    table, notes = analyze(tmp_path)
    t = table.set_index("parameter")
    s1 = {"x1": 0.3139, "x2": 0.4424, "x3": 0.0}
    st = {"x1": 0.5576, "x2": 0.4424, "x3": 0.2437}
    for p in s1:
        assert t.loc[p, "S1"] == pytest.approx(s1[p], abs=0.05)
        assert t.loc[p, "ST"] == pytest.approx(st[p], abs=0.05)


def test_example_sobol_study_runs_end_to_end(tmp_path, cluster):
    """The shipped example, with n = 4 base samples to keep CI short (40 runs)."""
    from typer.testing import CliRunner

    from kneedyn.cli import app

    text = (EXAMPLES / "sobol_attachments.toml").read_text().replace("n = 256 ", "n = 4 ")
    assert tomllib.loads(text)["design"]["n"] == 4
    f = tmp_path / "study.toml"
    f.write_text(text)
    out = tmp_path / "out"
    runner = CliRunner()
    res = runner.invoke(app, ["sweep", str(f), "--scheduler", cluster.scheduler_address, "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert len(read_runs(out)) == 40
    res = runner.invoke(app, ["sensitivity", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "sensitivity.csv").is_file() and (out / "sensitivity.png").stat().st_size > 5000


def test_bad_study_files_name_the_field(tmp_path):
    with pytest.raises(InputError, match=r"parameters\.ligaments\.XX\.stiffness: the model has no ligament .XX."):
        grid_study(parameters={"ligaments.XX.stiffness": {"values": [1.0]}})
    with pytest.raises(InputError, match="outputs.summaries: unknown output 'peak_F_ZZ'"):
        grid_study(outputs={"summaries": ["peak_F_ZZ"]})
    with pytest.raises(InputError, match="zero base value"):
        Study.from_dict({"study": {"name": "x"}, "design": {"method": "sobol", "n": 4},
                         "parameters": {"ligaments.LC.tibia_x": {"relative": 0.2}}})


def test_unreachable_scheduler_is_a_plain_error(tmp_path):
    with pytest.raises(InputError, match="--scheduler: cannot reach the Dask scheduler at tcp://127.0.0.1:9"):
        run_sweep(grid_study(), tmp_path, scheduler="tcp://127.0.0.1:9", connect_timeout=1.0)


def test_series_are_streamed_to_disk_when_asked(tmp_path, cluster):
    study = grid_study(study={"save_series": True}, parameters={"load.amplitude": {"values": [60.0, 100.0]},
                                                              "ligaments.AC.stiffness": {"values": [30e6]}})
    run_sweep(study, tmp_path, scheduler=cluster.scheduler_address)
    files = sorted((tmp_path / "series").glob("run-*.parquet"))
    assert [f.name for f in files] == ["run-000000.parquet", "run-000001.parquet"]
    r = kneedyn.read_result(files[1])
    assert r.metadata["loads"]["force"]["amplitude"] == 100.0
    assert r.summary()["peak_F_AC"] == read_runs(tmp_path)["peak_F_AC"].iloc[1]


def test_zero_workers_is_refused(tmp_path):
    with pytest.raises(InputError, match="--workers"):
        run_sweep(grid_study(), tmp_path, workers=0)


def test_morris_screening_ranks_the_ishigami_inputs(tmp_path, cluster):
    """Morris mu* of Ishigami: x1 and x3 (through its interaction with x1) matter, and with
    b = 0.1 the x2 term 7 sin^2 x2 is the largest elementary effect on average."""
    pi = float(np.pi)
    study = Study.from_dict({
        "study": {"name": "morris", "evaluator": "ishigami", "chunk_size": 200},
        "design": {"method": "morris", "n": 100, "levels": 4, "seed": 3},
        "parameters": {f"x{i}": {"bounds": [-pi, pi]} for i in (1, 2, 3)},
    })
    run_sweep(study, tmp_path, scheduler=cluster.scheduler_address)
    table, _ = analyze(tmp_path)
    mu = table.set_index("parameter")["mu_star"]
    assert set(table.columns) >= {"mu", "mu_star", "mu_star_conf", "sigma"}
    assert (mu > 0.5).all()
    # the x3 effect exists only through x1 (b x3^4 sin x1): its mean signed effect mu ~ 0
    t = table.set_index("parameter")
    assert abs(t.loc["x3", "mu"]) < 0.5 * t.loc["x3", "mu_star"]


def test_sensitivity_needs_a_sampling_design(tmp_path, cluster):
    run_sweep(grid_study(), tmp_path, scheduler=cluster.scheduler_address)
    with pytest.raises(InputError, match="need a sobol or morris design"):
        analyze(tmp_path)


def test_contact_tension_failures_are_recorded_with_their_reason(tmp_path, cluster):
    study = grid_study(solver={"unilateral": True}, parameters={"load.amplitude": {"values": [60.0, 180.0]},
                                                              "ligaments.AC.stiffness": {"values": [30e6]}})
    stats = run_sweep(study, tmp_path, scheduler=cluster.scheduler_address)
    runs = read_runs(tmp_path)
    assert stats.failed_runs == 2 and (runs["status"] == "CONTACT_TENSION").all()
    assert runs["error"].str.contains("would have to pull").all()
    assert runs["peak_F_AC"].notna().all()  # the summaries up to the failure are kept


def test_ctrl_c_in_a_sweep_exits_130_quietly_and_keeps_the_finished_chunks(tmp_path):
    """Ctrl-C in a terminal sends SIGINT to the whole process group: the client must stop
    with exit 130 and one sentence, the workers must not print tracebacks or warnings, and the
    parts written so far must be complete (a resume then finishes the study)."""
    import subprocess
    import sys
    import time

    text = (EXAMPLES / "sobol_attachments.toml").read_text().replace("n = 256 ", "n = 2048 ")
    f = tmp_path / "study.toml"
    f.write_text(text)
    out = tmp_path / "sweep"
    # A terminal's foreground job has SIGINT at its default. A job a shell starts in the background
    # (`pytest ... &`, nohup) ignores it, a process that starts so keeps it ignored (Python
    # then installs no handler), and a child inherits that: give the sweep a terminal's.
    proc = subprocess.Popen([sys.executable, "-m", "kneedyn.cli", "sweep", str(f), "--out", str(out), "--workers", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 300
    while len(list((out / "runs").glob("part-*.parquet"))) < 3 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert proc.poll() is None, "the sweep ended before it could be interrupted"
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, f"rc {proc.returncode}; stdout: {stdout[-500:]!r}; stderr: {stderr!r}"
    assert "Traceback" not in stderr and "WARNING" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    assert "interrupted" in stderr and "--resume" in stderr
    runs = read_runs(out)  # every part that exists reads back whole
    assert 0 < len(runs) < 20480 and runs["run_id"].is_unique


def test_threaded_local_sweep_equals_the_process_cluster_bit_for_bit(tmp_path, cluster):
    """The default local cluster runs the compiled (nogil) solver on threads of this process;
    the rows must be those of worker processes, bit for bit."""
    study = grid_study()
    run_sweep(study, tmp_path / "threads", workers=2)
    run_sweep(study, tmp_path / "processes", scheduler=cluster.scheduler_address)
    a, b = read_runs(tmp_path / "threads"), read_runs(tmp_path / "processes")
    assert len(a) == 12 and a.equals(b)


@pytest.mark.parametrize("mode", [[], ["--processes"]], ids=["threads", "processes"])
def test_a_local_sweep_is_quiet_when_another_cluster_holds_the_dashboard_port(tmp_path, mode):
    """Dask's scheduler serves HTTP even without a dashboard, on 8787 by default, and warns on
    stderr when that port is taken: a local sweep must say nothing of another cluster's port."""
    import socket
    import subprocess
    import sys

    f = tmp_path / "study.toml"
    f.write_text('[study]\nname = "ishigami"\nevaluator = "ishigami"\nchunk_size = 8\n'
                 '[design]\nmethod = "sobol"\nn = 8\nseed = 1\n'
                 '[parameters]\nx1 = { bounds = [-3.0, 3.0] }\nx2 = { bounds = [-3.0, 3.0] }\nx3 = { bounds = [-3.0, 3.0] }\n')
    holder = socket.socket()
    try:
        holder.bind(("", 8787))  # if something else holds it already, it is in use all the same
        holder.listen()
    except OSError:
        pass
    try:
        proc = subprocess.run([sys.executable, "-m", "kneedyn.cli", "sweep", str(f), "--out", str(tmp_path / "out"),
                               "--workers", "2", *mode], capture_output=True, text=True, timeout=300)
    finally:
        holder.close()
    assert proc.returncode == 0, proc.stderr
    assert "already in use" not in proc.stderr and "Warning" not in proc.stderr, proc.stderr
    assert len(read_runs(tmp_path / "out")) == 8 * (3 + 2)

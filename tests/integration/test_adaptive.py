"""Error-controlled steps (issue 14): accuracy against the reference at the default tolerance,
convergence with the tolerance, landing on jumps and stop conditions, the events of the
rigid-unilateral contact, the uniform-grid output, and the settings' errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

import kneedyn
from kneedyn.errors import InputError
from kneedyn.simulate import SolverSettings, integrate, integrate_elements
from kneedyn.solve.adaptive import DEFAULT_TOL
from kneedyn.solve.reference import simulate_reference
from kneedyn.studies.verify import energy_accounted

from .test_unilateral import T_OFF, assert_bounces, bouncing_body, closed_form_impacts

PAPER_CASES = {
    "rect 60 N 0.05 s": kneedyn.RectangularPulse(60.0, 0.05),
    "rect 60 N 0.15 s": kneedyn.RectangularPulse(60.0, 0.15),
    "exp-sine 60 N 0.05 s": kneedyn.ExpSinePulse(60.0, 0.05),
    "rect 180 N 0.05 s": kneedyn.RectangularPulse(180.0, 0.05),
}


@pytest.fixture(scope="module")
def paper():
    return kneedyn.load_preset("moeinzadeh1983")


def _against_reference(model, load, **kw):
    r = kneedyn.simulate(model, force=load, t_end=0.6, stop_at_turning_point=True, adaptive=True, **kw)
    t = r.table
    ref = simulate_reference(model, force=load, t_eval=t["time"].to_numpy()).table
    ligs = [f"F_{n}" for n in r.ligament_names]
    peak_lig = max(float(ref[c].abs().max()) for c in ligs)
    return r, {
        "flexion_deg": float(np.abs(t["flexion"] - ref["flexion"]).max()),
        "N_rel": float(np.abs(t["N"] - ref["N"]).max() / ref["N"].abs().max()),
        "lig_rel": max(float(np.abs(t[c] - ref[c]).max()) for c in ligs) / peak_lig,
        "peak_N_rel": abs(float(t["N"].max()) - float(ref["N"].max())) / float(ref["N"].max()),
    }


@pytest.mark.parametrize("name", list(PAPER_CASES))
def test_the_default_tolerance_keeps_every_paper_case_within_the_issues_accuracy(paper, name):
    """At every accepted step: flexion within 0.01 deg of the reference, N and the ligament forces
    within 0.5 % of their peaks (the ligaments: of the largest one's, as kneedyn verify does), the
    peak N within 0.5 %; the run stops as the fixed-step run does."""
    load = PAPER_CASES[name]
    r, d = _against_reference(paper, load)
    fixed = kneedyn.simulate(paper, force=load, t_end=0.6, stop_at_turning_point=True)
    assert r.metadata["status"] == fixed.metadata["status"]
    assert d["flexion_deg"] <= 0.01, d
    assert d["N_rel"] <= 0.005 and d["lig_rel"] <= 0.005 and d["peak_N_rel"] <= 0.005, d
    steps = r.metadata["solver"]["adaptive"]["steps"]
    assert steps["accepted"] == r.metadata["steps"] and steps["accepted"] < fixed.metadata["steps"]
    assert steps["smallest_step_s"] <= steps["largest_step_s"]


def test_the_error_falls_with_the_tolerance_as_a_second_order_method_s_should(paper):
    """The steps scale as tol^(1/3) (local error h^3) and the global error as h^2, i.e. tol^(2/3):
    100 times tighter gives about 21 times less; accepted between 7 and 65 times."""
    load = PAPER_CASES["rect 60 N 0.05 s"]
    loose = _against_reference(paper, load, tol=1e-6)[1]["flexion_deg"]
    tight = _against_reference(paper, load, tol=1e-8)[1]["flexion_deg"]
    assert 7.0 <= loose / tight <= 65.0, (loose, tight)


def test_steps_land_on_the_load_s_jump_and_on_the_flexion_limit(paper):
    """A pulse ending off any grid has a row at its end; the 180 N case stops exactly at -6 deg."""
    r = kneedyn.simulate(paper, force=kneedyn.RectangularPulse(180.0, 0.05037), t_end=0.6, adaptive=True)
    t = r.table
    assert np.min(np.abs(t["time"] - 0.05037)) <= 1e-12
    assert r.metadata["status"] == "FLEXION_LIMIT"
    assert t["flexion"].iloc[-1] == pytest.approx(-6.0, abs=1e-9)
    assert (t["flexion"].iloc[:-1] > -6.0).all()
    assert np.all(np.diff(t["time"]) > 0.0)


def test_the_energy_balance_closes_at_every_accepted_step(paper):
    """Each step's external work is its own (trapezoidal in the load, the jump landed on): W_ext
    matches KE + U_lig to 1e-3 of the work."""
    r = kneedyn.simulate(paper, force=PAPER_CASES["rect 180 N 0.05 s"], t_end=0.6, adaptive=True)
    t = r.table
    assert np.abs(t["W_ext"] - energy_accounted(t)).max() <= 1e-3 * t["W_ext"].abs().max()


def test_uniform_output_interpolates_the_steps_and_records_how(paper):
    """output_dt: rows on the grid, by the steps' cubic Hermite interpolant; at the steps' own
    times it returns their rows; the metadata says which output it is and counts the steps."""
    load = PAPER_CASES["rect 60 N 0.05 s"]
    steps = kneedyn.simulate(paper, force=load, t_end=0.1, adaptive=True)
    grid = kneedyn.simulate(paper, force=load, t_end=0.1, adaptive=True, output_dt=1e-3)
    tg = grid.table
    assert np.allclose(tg["time"], np.arange(101) * 1e-3, atol=1e-15)
    a = grid.metadata["solver"]["adaptive"]
    assert a["output"].startswith("uniform grid") and a["output_dt_s"] == 1e-3
    assert steps.metadata["solver"]["adaptive"]["output"] == "accepted steps"
    assert a["steps"] == steps.metadata["solver"]["adaptive"]["steps"]
    assert tg["iterations"].sum() == steps.table["iterations"].sum()
    ref = simulate_reference(paper, force=load, t_eval=tg["time"].to_numpy()).table
    assert np.abs(tg["flexion"] - ref["flexion"]).max() <= 0.01
    # the interpolant at the steps' own times gives their rows
    ts = steps.table
    raw = integrate(paper, force=load, settings=SolverSettings(t_end=0.1, adaptive=True, output_dt=1e-3))
    from kneedyn.solve.adaptive import resample

    raw_steps = integrate(paper, force=load, settings=SolverSettings(t_end=0.1, adaptive=True))
    n, nq, nf = raw_steps.Z.shape[1], raw.system.nq, raw.LF.shape[1]
    T = ts["time"].to_numpy()
    m = T.size
    Zo, Vo, Ao = np.zeros((m, n)), np.zeros((m, nq)), np.zeros((m, nq))
    LF, LL, LR, LD = np.zeros((m, nf)), np.zeros((m, nf)), np.zeros((m, nf)), np.zeros((m, raw.LD.shape[1]))
    A = np.zeros((m, nq))
    resample(raw_steps.system, T, np.ascontiguousarray(raw_steps.Z), np.ascontiguousarray(raw_steps.V), A, T,
             Zo, Vo, Ao, LF, LL, LR, LD)
    assert np.abs(Zo - raw_steps.Z).max() <= 1e-12
    assert np.abs(Vo[:, :nq] - raw_steps.V).max() <= 1e-9
    assert np.abs(LF - raw_steps.LF).max() <= 1e-8


@pytest.mark.parametrize("e", [0.0, 0.6])
def test_a_bouncing_body_s_impacts_are_located_exactly(e):
    """Newmark is exact in free flight under constant forces, whatever the step: the adaptive
    stepper finds the closed form's lift-off and impacts to 1e-9 s, with two rows at each impact
    (before and after the impulse)."""
    expected = closed_form_impacts(e)
    t_end = round(expected[-1][0] + 0.02, 4)
    raw = integrate_elements(bouncing_body(e), settings=SolverSettings(t_end=t_end, dt=1e-4, stop_flexion_deg=None,
                                                                       adaptive=True))
    assert_bounces(raw, expected, approach_rel=1e-8)
    for got in raw.event_list()[1:]:
        rows = np.flatnonzero(raw.time == got["time_s"])
        assert rows.size == 2  # before and after the impulse
        assert raw.V[rows[0], 1] != raw.V[rows[1], 1]
    assert raw.settings["adaptive"]["steps"]["accepted"] < round(t_end / 1e-4)
    assert np.min(np.abs(raw.time - T_OFF)) <= 1e-12


def test_the_unilateral_knee_s_events_match_the_reference():
    """The rigid-unilateral preset, rect 180 N: the same events as the reference, within 5e-5 s."""
    m = kneedyn.load_preset("moeinzadeh1983-unilateral")
    load = kneedyn.RectangularPulse(180.0, 0.05)
    r = kneedyn.simulate(m, force=load, t_end=0.1, adaptive=True)
    ref = simulate_reference(m, force=load, t_eval=r.table["time"].to_numpy())
    a, b = r.metadata["contact_events"], ref.metadata["contact_events"]
    assert [x["kind"] for x in a] == [x["kind"] for x in b] and a
    assert max(abs(x["time_s"] - y["time_s"]) for x, y in zip(a, b)) <= 5e-5
    assert np.abs(r.table["flexion"] - ref.table["flexion"]).max() <= 0.01


def test_rows_beyond_the_first_allocation_are_kept(paper):
    """A run needing more rows than first allocated (1,024 here) is rerun with room: same rows."""
    raw = integrate(paper, force=PAPER_CASES["rect 180 N 0.05 s"],
                    settings=SolverSettings(t_end=0.06, dt=1e-4, adaptive=True, tol=1e-10))
    assert raw.rows > 1024 and raw.status == kneedyn.Status.END_TIME
    assert raw.time[-1] == pytest.approx(0.06, abs=1e-15) and np.all(np.diff(raw.time) > 0)


def test_the_fixed_step_default_is_untouched(paper):
    """Without adaptive the solver record is the paper's method and nothing adaptive is in it."""
    r = kneedyn.simulate(paper, force=PAPER_CASES["rect 60 N 0.05 s"], t_end=0.01)
    assert "adaptive" not in r.metadata["solver"] and r.metadata["solver"]["dt_s"] == 1e-4
    assert DEFAULT_TOL == 2e-8


@pytest.mark.parametrize("kw, field", [
    ({"output_dt": 1e-3}, "output_dt"),
    ({"max_step": 1e-3}, "max_step"),
    ({"adaptive": True, "tol": 0.0}, "tol"),
    ({"adaptive": True, "tol": math.nan}, "tol"),
    ({"adaptive": True, "output_dt": -1.0}, "output_dt"),
    ({"adaptive": True, "max_step": 1e-5}, "max_step"),
])
def test_impossible_adaptive_settings_name_their_field(paper, kw, field):
    with pytest.raises(InputError) as exc:
        kneedyn.simulate(paper, force=PAPER_CASES["rect 60 N 0.05 s"], t_end=0.01, **kw)
    assert exc.value.field == field


def test_cli_runs_adaptive_and_refuses_tol_without_it(tmp_path):
    from typer.testing import CliRunner

    from kneedyn.cli import app
    from kneedyn.solve.result import read_metadata

    out = tmp_path / "a.csv"
    r = CliRunner().invoke(app, ["run", "--adaptive", "--tol", "1e-7", "--t-end", "0.1", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "adaptive steps:" in r.output
    meta = read_metadata(out)
    assert meta["solver"]["adaptive"]["tol"] == 1e-7 and meta["solver"]["adaptive"]["steps"]["accepted"] > 0
    r = CliRunner().invoke(app, ["run", "--tol", "1e-7", "--t-end", "0.1"])
    assert r.exit_code != 0 and "--tol applies to error-controlled steps only" in r.output
    assert "Traceback" not in r.output


def test_a_sweep_run_takes_adaptive_steps(paper):
    """A study's [solver] takes every keyword of simulate: a sweep's run (the worker's own
    function, no cluster) with adaptive steps gives the adaptive run's summary."""
    from kneedyn.studies.sweep import RunSpec, evaluate_run

    settings = SolverSettings(t_end=0.3, stop_at_turning_point=True, adaptive=True)
    rs = RunSpec(paper, {"shape": "rect", "amplitude": 60.0, "duration": 0.05}, ("ligaments.AC.stiffness",),
                 settings, "knee", ("peak_N", "turning_time"), None)
    row = evaluate_run(rs, 0, np.array([paper.ligament("AC").stiffness]))
    assert row["ok"], row["error"]
    direct = kneedyn.simulate(paper, force=PAPER_CASES["rect 60 N 0.05 s"], t_end=0.3, stop_at_turning_point=True,
                              adaptive=True).summary()
    assert row["peak_N"] == direct["peak_N"] and row["turning_time"] == direct["turning_time"]

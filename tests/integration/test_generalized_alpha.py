"""The generalized-alpha integrator (Arnold & Bruls 2007): settings, rho_inf = 1 against the
paper's rule, observed order 2 for positions, velocities and multipliers, the damped
alternation of the contact forces, the energy balance with E_num, and the rigid-unilateral
contact's events and N >= 0 under it.

Measured values behind the bounds are in docs/model.md, "Generalized-alpha".
"""

from __future__ import annotations

import importlib.resources
import math
import tomllib

import numpy as np
import pytest
from typer.testing import CliRunner

import kneedyn
from kneedyn.cli import app
from kneedyn.errors import InputError
from kneedyn.presets import model_from_dict
from kneedyn.simulate import SolverSettings
from kneedyn.solve.newmark import NewtonSettings, generalized_alpha
from kneedyn.solve.reference import simulate_reference
from kneedyn.solve.result import two_step_alternation

GA = "generalized-alpha"
RECT60 = kneedyn.RectangularPulse(60.0, 0.05)
TIGHT = NewtonSettings(rtol=1e-12)


@pytest.fixture(scope="module")
def unilateral_model() -> kneedyn.KneeModel:
    return kneedyn.load_preset("moeinzadeh1983-unilateral")


def _run(model, integrator=GA, rho=None, **kw):
    kw.setdefault("force", RECT60)
    return kneedyn.simulate(model, integrator=integrator, rho_inf=rho, **kw)


def test_parameters_are_chung_hulbert():
    am, af, beta, gamma = generalized_alpha(1.0)
    assert (am, af, beta, gamma) == (0.5, 0.5, 0.25, 0.5)  # the trapezoidal rule
    am, af, beta, gamma = generalized_alpha(0.5)
    assert am == pytest.approx(0.0) and af == pytest.approx(1 / 3) and gamma == pytest.approx(5 / 6)
    assert beta == pytest.approx((gamma + 0.5) ** 2 / 4)


@pytest.mark.parametrize("settings, field", [
    (dict(integrator="hht"), "integrator"),
    (dict(integrator=GA, rho_inf=1.5), "rho_inf"),
    (dict(integrator=GA, rho_inf=-0.1), "rho_inf"),
    (dict(integrator=GA, rho_inf=math.nan), "rho_inf"),
    (dict(rho_inf=0.8), "rho_inf"),  # with newmark
    (dict(integrator=GA, adaptive=True), "integrator"),
])
def test_bad_settings_name_the_field(settings, field):
    with pytest.raises(InputError) as exc:
        SolverSettings(**settings)
    assert exc.value.field == field
    assert str(exc.value).count(".") >= 1 and "\n" not in str(exc.value)


def test_default_rho_and_metadata(paper_model):
    assert SolverSettings(integrator=GA).rho_inf == 0.9
    r = _run(paper_model, t_end=0.01)
    solver = r.metadata["solver"]
    assert solver["integrator"] == GA and solver["rho_inf"] == 0.9
    assert solver["generalized_alpha"]["gamma"] == pytest.approx(0.5 + 0.9 / 1.9 - 0.8 / 1.9)
    assert r.metadata["units"]["E_num"] == "J"
    assert kneedyn.simulate(paper_model, force=RECT60, t_end=0.01).metadata["solver"]["integrator"] == "newmark"
    assert "E_num" not in kneedyn.simulate(paper_model, force=RECT60, t_end=0.01).table


def test_rho_one_is_the_paper_rule(paper_model):
    """rho_inf = 1 gives (alpha_m, alpha_f, beta, gamma) = (1/2, 1/2, 1/4, 1/2) and a = q'' at the
    start: the trapezoidal rule, written with other operations (round-off apart, with Newton
    converged far below the paper's 0.01 %). The motion agrees to 1e-8 of its range; the contact
    force to 1e-5 of its peak, as its undamped period-2 mode (the rule's own) keeps and adds up
    the two codes' different round-off (measured 2.4e-6 by 0.1 s)."""
    a = kneedyn.simulate(paper_model, force=RECT60, t_end=0.1, newton=TIGHT).table
    b = _run(paper_model, rho=1.0, t_end=0.1, newton=TIGHT).table
    for col, rel in (("x0", 1e-8), ("y0", 1e-8), ("flexion", 1e-8), ("vx0", 1e-8), ("F_AC", 1e-8), ("KE", 1e-8),
                     ("N", 1e-5)):
        scale = np.abs(a[col]).max()
        assert np.abs(a[col] - b[col]).max() <= rel * scale, col
    assert np.abs(b["E_num"]).max() <= 1e-5 * b["W_ext"].abs().max()


def _errors(model, rho, force, window, dts=(4e-4, 2e-4, 1e-4), fine=2.5e-5):
    """Largest differences over ``window`` = (t0, t1) from a run at ``fine``: (x0, vx0, N) per dt."""
    ref = _run(model, rho=rho, force=force, t_end=0.08, dt=fine, stop_flexion_deg=None, newton=TIGHT).table
    out = []
    for dt in dts:
        t = _run(model, rho=rho, force=force, t_end=0.08, dt=dt, stop_flexion_deg=None, newton=TIGHT).table
        r = ref.iloc[:: int(round(dt / fine))].reset_index(drop=True)
        k0, k1 = int(round(window[0] / dt)), int(round(window[1] / dt)) + 1
        out.append([float(np.abs(t[c].to_numpy()[k0:k1] - r[c].to_numpy()[k0:k1]).max()) for c in ("x0", "vx0", "N")])
    return np.array(out)


@pytest.mark.parametrize("rho", [0.8, 0.5])
def test_observed_order_two_for_positions_velocities_multipliers(paper_model, rho):
    """The paper case, exp-sine 60 N 0.15 s (smooth: no jump of the load), over 0.01-0.08 s: log2
    of the ratio of successive errors at 4e-4, 2e-4, 1e-4 s against 2.5e-5 s (measured values in
    docs/model.md). The window starts at 0.01 s because the start a = q''(0) leaves the
    multipliers an O(h) transient that decays as rho_inf^n (Arnold & Bruls 2007, sec. 4): after
    0.01 s it is below 0.8^25 = 0.4 % of its start at the coarsest step. The band 1.8-2.2 allows
    the fine run's own error (1/16 of the finest step's)."""
    e = _errors(paper_model, rho, kneedyn.ExpSinePulse(60.0, 0.15), window=(0.01, 0.08))
    orders = np.log2(e[:-1] / e[1:])
    assert np.all((orders >= 1.8) & (orders <= 2.2)), orders


def test_paper_rule_multipliers_do_not_converge_where_generalized_alpha_does(paper_model):
    """The contrast that makes the test above able to fail: under the paper's rule (rho_inf = 1)
    the contact force's period-2 ripple does not fall with dt (order about 0)."""
    e = _errors(paper_model, 1.0, kneedyn.ExpSinePulse(60.0, 0.15), window=(0.01, 0.08))
    assert math.log2(e[0, 2] / e[-1, 2]) < 1.0
    assert np.all(np.log2(e[:-1, 0] / e[1:, 0]) >= 1.8)  # the positions are second order all the same


def _rigid_patella():
    d = tomllib.loads((importlib.resources.files("kneedyn.presets") / "knee-with-patella.toml").read_text())
    d["patella"]["contact"] = {"law": "rigid"}
    return model_from_dict(d, "knee-with-patella, rigid patellofemoral contact")


def test_rigid_patellofemoral_contact_does_not_ring():
    """Quadriceps exp-sine 400 N 0.1 s to 0.1 s: the paper's rule alternates N_pf by 7.9 % of its
    peak; generalized-alpha (rho_inf = 0.8) by 0.3 %, and that is the history's kinks (ligaments
    going taut): the lasting alternation is 0.07 %."""
    knee = _rigid_patella()
    loads = (knee.quadriceps(kneedyn.ExpSinePulse(400.0, 0.1)),)
    out = {}
    for integ, rho in (("newmark", None), (GA, 0.8)):
        t = kneedyn.simulate(knee, loads=loads, t_end=0.1, integrator=integ, rho_inf=rho).table
        n = t["N_pf"].to_numpy()
        out[integ] = (two_step_alternation(n) / np.abs(n).max(), two_step_alternation(n, sustained=True) / np.abs(n).max())
    assert out["newmark"][0] > 0.05 and out["newmark"][1] > 0.05
    assert out[GA][0] <= 0.005 and out[GA][1] <= 0.001


def test_unilateral_impact_does_not_ring_and_never_pulls(unilateral_model):
    """rect 180 N 0.05 s to 0.1 s: a lift-off and a plastic impact, located to the reference's
    times; after the impact the raw N alternates by 6.1 % of its peak under the paper's rule and
    by 0.04 % under generalized-alpha (rho_inf = 0.8); N >= 0 on every row; the energy balance
    closes with E_num, which is positive and a small fraction of the work."""
    r = kneedyn.simulate(unilateral_model, force=kneedyn.RectangularPulse(180.0, 0.05), t_end=0.1, integrator=GA,
                         rho_inf=0.8)
    t = r.table
    kinds = [e["kind"] for e in r.metadata["contact_events"]]
    assert kinds == ["lift-off", "impact-contact"]
    impact = r.metadata["contact_events"][1]["time_s"]
    n = t["N"].to_numpy()
    assert n.min() >= 0.0
    after = t["time"].to_numpy() > impact
    assert two_step_alternation(n[after]) / np.abs(n).max() <= 0.005
    stored = t["KE"] + t["U_lig"]
    assert np.allclose(t["W_ext"], stored - stored.iloc[0] + t["E_contact"] + t["E_num"], rtol=0, atol=1e-12)
    assert 0.0 < t["E_num"].iloc[-1] <= 1e-4 * t["W_ext"].iloc[-1]
    # the events against the reference (lift-off 0.0257074 s, impact 0.0442736 s): generalized-alpha locates them
    # on the consistent N, 1.0 and 1.1 us off; the paper's rule's lift-off, on its rippling N, is 20 us early
    ref = simulate_reference(unilateral_model, kneedyn.RectangularPulse(180.0, 0.05), t_end=0.05,
                             t_eval=np.arange(501) * 1e-4).metadata["contact_events"]
    ga = r.metadata["contact_events"]
    assert abs(ga[0]["time_s"] - ref[0]["time_s"]) <= 3e-6 and abs(ga[1]["time_s"] - ref[1]["time_s"]) <= 3e-6
    newmark = kneedyn.simulate(unilateral_model, force=kneedyn.RectangularPulse(180.0, 0.05), t_end=0.1)
    assert abs(newmark.metadata["contact_events"][0]["time_s"] - ref[0]["time_s"]) > 1e-5
    nn = newmark.table["N"].to_numpy()
    assert two_step_alternation(nn[newmark.table["time"].to_numpy() > impact]) / np.abs(nn).max() > 0.03


DISTRACTION = kneedyn.BodyLoad("F_dis", kneedyn.RectangularPulse(20.0, 0.05), direction=(0.0, -1.0))


@pytest.mark.parametrize("integrator", ["newmark", GA])
def test_unilateral_contact_pulled_at_the_start_parts_at_once(unilateral_model, integrator):
    """A distraction from t = 0: the first row has N = 0 (not the bilateral multiplier's pull), a
    lift-off at t = 0 is recorded, and no row reports tension."""
    r = kneedyn.simulate(unilateral_model, loads=(DISTRACTION,), t_end=0.02, integrator=integrator)
    assert r.table["N"].iloc[0] == 0.0 and r.table["N"].min() >= 0.0
    assert r.metadata["contact_events"][0]["kind"] == "lift-off" and r.metadata["contact_events"][0]["time_s"] == 0.0
    assert not r.metadata["contact_tension"]["occurred"]


def test_bilateral_contact_still_reports_its_tension(paper_model):
    r = kneedyn.simulate(paper_model, loads=(DISTRACTION,), t_end=0.002)
    assert r.table["N"].iloc[0] < 0.0 and r.metadata["contact_tension"]["occurred"]
    assert r.metadata["contact_tension"]["bilateral"]


def test_cli_integrator_options(tmp_path):
    runner = CliRunner()
    out = tmp_path / "ga.parquet"
    r = runner.invoke(app, ["run", "--integrator", GA, "--rho-inf", "0.8", "--t-end", "0.01", "--out", str(out)])
    assert r.exit_code == 0, r.output
    res = kneedyn.read_result(out)
    assert res.metadata["solver"]["integrator"] == GA and res.metadata["solver"]["rho_inf"] == 0.8
    assert "E_num" in res.table
    for args, field in ((["--integrator", "hht"], "integrator"), (["--rho-inf", "0.5"], "rho_inf"),
                        (["--integrator", GA, "--rho-inf", "2"], "rho_inf")):
        r = runner.invoke(app, ["run", "--t-end", "0.01", *args])
        assert r.exit_code == 2 and field in r.output, r.output


def test_preset_solver_section_sets_the_integrator():
    d = tomllib.loads((importlib.resources.files("kneedyn.presets") / "moeinzadeh1983.toml").read_text())
    d["solver"] = {"integrator": GA, "rho_inf": 0.7}
    m = model_from_dict(d, "test")
    r = kneedyn.simulate(m, force=RECT60, t_end=0.005)
    assert r.metadata["solver"]["integrator"] == GA and r.metadata["solver"]["rho_inf"] == 0.7
    assert kneedyn.simulate(m, force=RECT60, t_end=0.005, integrator="newmark").metadata["solver"]["integrator"] == "newmark"
    d["solver"] = {"rho_inf": 0.7}
    with pytest.raises(InputError) as exc:
        model_from_dict(d, "test")
    assert exc.value.field == "solver.rho_inf"
    d["solver"] = {"integrator": GA, "rho_inf": 1.2}
    with pytest.raises(InputError) as exc:
        model_from_dict(d, "test")
    assert exc.value.field == "solver.rho_inf"


def test_verify_compares_raw_multipliers_under_generalized_alpha(unilateral_model):
    """``kneedyn verify`` under generalized-alpha: the unilateral knee's N against the reference
    without the three-point mean, within the same limits (measured 3.5e-5 of the peak)."""
    from kneedyn.studies.verify import run_verify

    report = run_verify(unilateral_model, quick=True, solver={"integrator": GA, "rho_inf": 0.8})
    assert report["passed"], report
    assert all(c["multipliers"] == "raw" and c["integrator"] == GA for c in report["cases"])
    assert max(c["d_N_rel"] for c in report["cases"]) <= 2e-4
    r = CliRunner().invoke(app, ["verify", "--quick", "--rho-inf", "0.5"])
    assert r.exit_code == 2 and "rho_inf" in r.output


def test_study_solver_takes_the_integrator(tmp_path):
    from kneedyn.studies.study import Study

    base = {"study": {"name": "ga"}, "parameters": {"load.amplitude": {"values": [20.0, 60.0]}}, "design": {"method": "grid"}}
    s = Study.from_dict({**base, "solver": {"integrator": GA, "rho_inf": 0.6, "t_end": 0.01}}, tmp_path)
    assert s.spec.solver.integrator == GA and s.spec.solver.rho_inf == 0.6
    with pytest.raises(InputError) as exc:
        Study.from_dict({**base, "solver": {"rho_inf": 0.6}}, tmp_path)
    assert "rho_inf" in str(exc.value)


def test_load_jump_inside_a_step(paper_model):
    """A pulse whose end is off the time grid (0.04995 s at dt = 1e-4 s): the step is split at
    the jump (trapezoidal up to it, a restarting at the acceleration after it). Against the
    reference: flexion within 1e-4 deg (measured 8.5e-5); N within 0.3 % of its peak on the rows
    just after the jump, where the restart's transient decays by rho_inf per step (measured 0.25 %,
    0.21 %, 0.16 %, 0.11 %), and 0.1 % elsewhere; the paper's rule's ripple grows to 3.3 % there."""
    load = kneedyn.RectangularPulse(60.0, 0.04995)
    t = _run(paper_model, rho=0.8, force=load, t_end=0.1).table
    ref = simulate_reference(paper_model, load, t_end=0.1, t_eval=t["time"].to_numpy()).table
    assert np.abs(t["flexion"] - ref["flexion"]).max() <= 1e-4
    err = np.abs(t["N"] - ref["N"]).to_numpy() / ref["N"].abs().max()
    near = np.abs(t["time"].to_numpy() - 0.05) <= 4.5e-4
    assert err[near].max() <= 3e-3 and err[~near].max() <= 1e-3
    assert np.isfinite(t["W_ext"]).all() and abs(t["E_num"].iloc[-1]) <= 1e-4 * t["W_ext"].abs().max()


def test_sweep_runs_generalized_alpha_one_by_one(tmp_path):
    """A study's [solver] integrator reaches every run: the chunk is not batched (the batch kernel
    is the paper's rule) and each run's summary is that of simulate under generalized-alpha."""
    from kneedyn.studies.study import Study
    from kneedyn.studies.sweep import read_runs, run_sweep

    study = Study.from_dict({
        "study": {"name": "ga", "chunk_size": 2}, "load": {"shape": "rect", "amplitude": 60.0, "duration": 0.05},
        "solver": {"t_end": 0.1, "integrator": GA, "rho_inf": 0.5}, "design": {"method": "grid"},
        "parameters": {"load.amplitude": {"values": [60.0, 100.0]}}, "outputs": {"summaries": ["peak_N", "end_flexion"]}})
    run_sweep(study, tmp_path, workers=1)
    runs = read_runs(tmp_path)
    assert runs["ok"].all() and len(runs) == 2
    direct = _run(kneedyn.load_preset("moeinzadeh1983"), rho=0.5, t_end=0.1).summary()
    newmark = kneedyn.simulate(kneedyn.load_preset("moeinzadeh1983"), force=RECT60, t_end=0.1).summary()
    row = runs[runs["load.amplitude"] == 60.0].iloc[0]
    assert row["peak_N"] == pytest.approx(direct["peak_N"], rel=1e-12) and row["peak_N"] != newmark["peak_N"]


@pytest.mark.parametrize("integrator, rho", [("hht", None), ("newmark", 0.5), ("generalized-alpha", 1.5),
                                             ("generalized-alpha", float("nan")), ("generalized-alpha", True)])
def test_a_run_and_a_model_file_refuse_an_integrator_with_one_sentence(integrator, rho):
    """SolverSettings and a model's [solver] section share one check (solve/integrators.py): the
    same case gives the same sentence, under the field of each."""
    from kneedyn.simulate import SolverSettings

    with pytest.raises(InputError) as run:
        SolverSettings(integrator=integrator, rho_inf=rho)
    with pytest.raises(InputError) as model:
        kneedyn.load_preset("moeinzadeh1983").replace(recommended_integrator=integrator, recommended_rho_inf=rho)
    assert model.value.field == "solver." + run.value.field
    assert str(model.value).split(": ", 1)[1] == str(run.value).split(": ", 1)[1]

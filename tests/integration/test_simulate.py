"""Whole simulations: invariants, the data sheet's reference figures, convergence, energy."""

import math

import numpy as np
import pytest

import kneedyn
from kneedyn import Status

from ..conftest import all_loads

# Data sheet, "What the independent solver obtained with these values (dt = 1e-4)".
# (pulse, AC peak, LC peak, contact peak, event, time [s], flexion [deg] or None)
REFERENCE = [
    (kneedyn.RectangularPulse(60.0, 0.05), 850, 135, 966, "turn", 0.232, 14.2),
    (kneedyn.RectangularPulse(60.0, 0.15), 2437, 304, 2738, "limit", 0.163, None),
    (kneedyn.ExpSinePulse(60.0, 0.05), 140, 53, 153, "turn", 0.435, 35.9),
    (kneedyn.RectangularPulse(180.0, 0.05), 2471, 375, 2788, "limit", 0.112, None),
]


@pytest.mark.parametrize("case", REFERENCE, ids=lambda c: f"{c[0].describe()['shape']}-{c[0].amplitude:g}N-{c[0].duration:g}s")
def test_reproduces_the_independent_solver_of_the_data_sheet(paper_model, case):
    pulse, ac, lc, n, event, t_event, flex = case
    # The sheet's peaks include the few ms after the turn (LC peaks just after it), and the
    # turn is confirmed once flexion has risen 2 deg (for the slow exp-sine return, 0.13 s
    # later): turning cases run to 0.45 s / 0.6 s, before the tibial contact leaves its domain.
    r = kneedyn.simulate(paper_model, force=pulse, t_end=0.45 if t_event < 0.3 else 0.6)
    s = r.summary()
    # The sheet prints whole newtons: 0.5 % covers its rounding and a fraction of a percent.
    assert s["peak_F_AC"] == pytest.approx(ac, rel=5e-3)
    assert s["peak_F_LC"] == pytest.approx(lc, rel=5e-3)
    assert s["peak_N"] == pytest.approx(n, rel=5e-3)
    if event == "turn":
        assert r.status is Status.END_TIME
        assert r.metadata["turning_point"]["time"] == pytest.approx(t_event, abs=6e-4)  # printed to 1 ms
        assert r.metadata["turning_point"]["flexion"] == pytest.approx(flex, abs=0.06)  # printed to 0.1 deg
    else:
        assert r.status is Status.FLEXION_LIMIT
        assert s["end_time"] == pytest.approx(t_event, abs=6e-4)
        assert -6.05 < s["end_flexion"] <= -6.0


def test_no_load_means_rest(paper_model):
    r = kneedyn.simulate(paper_model, t_end=0.2)
    t = r.table
    x0, y0, a = paper_model.start_pose()
    assert np.abs(t["x0"] - x0).max() < 1e-14
    assert np.abs(t["y0"] - y0).max() < 1e-14
    assert np.abs(t["alpha"] - math.degrees(a)).max() < 1e-12
    # round-off in the positions (1e-17 m) times the Newmark stiffness M 4/dt^2 ~ 1e9 N/m
    assert np.abs(t["N"]).max() < 1e-6
    assert t[[c for c in t.columns if c.startswith("F_")]].abs().to_numpy().max() < 1e-12


@pytest.mark.parametrize("load", list(all_loads().values()), ids=list(all_loads()))
def test_ligaments_never_push_and_elongation_sign_matches_force(paper_model, load):
    t = kneedyn.simulate(paper_model, force=load, t_end=0.15).table
    for lig in paper_model.ligaments:
        F, dL = t[f"F_{lig.name}"].to_numpy(), t[f"dL_{lig.name}"].to_numpy()
        assert (F >= 0).all()
        assert (F[dL <= 0] == 0).all()
        np.testing.assert_allclose(F[dL > 0], lig.stiffness * dL[dL > 0] ** 2, rtol=1e-10)


def _histories(model, pulse, dts, t_end):
    grid = np.linspace(0.0, t_end, int(round(t_end / dts[0])) + 1)
    out = []
    for dt in dts:
        t = kneedyn.simulate(model, force=pulse, t_end=t_end, dt=dt).table
        idx = np.round(grid / dt).astype(int)
        out.append(t[["flexion", "xc", "xpc", "F_AC"]].to_numpy()[idx])
    return out


@pytest.mark.parametrize("pulse", [kneedyn.RectangularPulse(60.0, 0.05), kneedyn.ExpSinePulse(60.0, 0.05)], ids=["rect", "expsine"])
def test_newmark_is_second_order(paper_model, pulse):
    """Halving dt changes the history about a quarter as much as the previous halving."""
    h = _histories(paper_model, pulse, [4e-4, 2e-4, 1e-4, 5e-5], 0.2)
    for col, name in enumerate(["flexion", "xc", "xpc", "F_AC"]):
        e = [np.abs(h[i][:, col] - h[i + 1][:, col]).max() for i in range(3)]
        orders = [math.log2(e[i] / e[i + 1]) for i in range(2)]
        for p in orders:
            assert 1.9 < p < 2.1, (name, e, orders)


def test_pulse_ends_off_the_time_grid_keep_second_order(paper_model):
    """Jumps inside a step are stepped onto (sub-step + acceleration jump): still order 2, and
    as accurate as a pulse that ends on the grid. Without it the order measured 0.94-0.97."""
    pulse = kneedyn.RectangularPulse(60.0, 0.05003, start=0.01017)
    h = _histories(paper_model, pulse, [4e-4, 2e-4, 1e-4, 5e-5], 0.2)
    e = [np.abs(h[i][:, 0] - h[i + 1][:, 0]).max() for i in range(3)]
    for p in (math.log2(e[0] / e[1]), math.log2(e[1] / e[2])):
        assert 1.9 < p < 2.1, e
    assert e[2] < 1e-3  # deg, between dt = 1e-4 and 5e-5
    t = kneedyn.simulate(paper_model, force=pulse, t_end=0.3).table
    assert np.abs(t["W_ext"] - t["KE"] - t["U_lig"]).max() < 1e-4 * t["W_ext"].abs().max()


@pytest.mark.parametrize("load", list(all_loads().values()), ids=list(all_loads()))
def test_external_work_equals_kinetic_plus_strain_energy(paper_model, load):
    """Frictionless contact does no work: W_ext = KE + U_lig.

    Newmark's trapezoidal rule makes the inertial part exact; what remains is the O(dt^2)
    quadrature error of the ligament and contact work, measured 5e-6 (rect), 1.6e-5 (exp-sine)
    and 6e-6 (table) of the work at dt = 1e-4; 1e-4 leaves room and is ten times tighter than
    the issue's 1e-3.
    """
    t = kneedyn.simulate(paper_model, force=load, t_end=0.3).table
    err = np.abs(t["W_ext"] - t["KE"] - t["U_lig"]).max()
    assert t["W_ext"].iloc[-1] > 0.01
    assert err < 1e-4 * t["W_ext"].abs().max()


def test_energy_error_falls_with_dt_squared(paper_model):
    errs = []
    for dt in (2e-4, 1e-4):
        t = kneedyn.simulate(paper_model, force=kneedyn.ExpSinePulse(60.0, 0.05), t_end=0.2, dt=dt).table
        errs.append(np.abs(t["W_ext"] - t["KE"] - t["U_lig"]).max())
    assert 3.0 < errs[0] / errs[1] < 5.0


def test_paper_findings_hold_qualitatively(paper_model):
    """AC, LC, MC elongate and PC shortens during extension; AC carries the most."""
    r = kneedyn.simulate(paper_model, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.6, stop_at_turning_point=True)
    end = r.table.iloc[-1]
    assert end["dL_AC"] > 0 and end["dL_LC"] > 0 and end["dL_MC"] > 0 and end["dL_PC"] < 0
    s = r.summary()
    assert s["peak_F_AC"] > 3 * max(s["peak_F_LC"], s["peak_F_MC"])


def test_contact_tension_is_recorded_by_default_and_stops_when_unilateral(paper_model):
    pulse = kneedyn.RectangularPulse(60.0, 0.05)
    r = kneedyn.simulate(paper_model, force=pulse, t_end=0.1)
    ct = r.metadata["contact_tension"]
    assert ct["occurred"] and ct["min_N"] < 0 and ct["relative_to_peak_N"] < 0.05
    with pytest.raises(kneedyn.SimulationFailed) as info:
        kneedyn.simulate(paper_model, force=pulse, t_end=0.1, unilateral=True)
    res = info.value.result
    assert res.status is Status.CONTACT_TENSION
    assert (res.table["N"] >= 0).all()
    assert res.table["time"].iloc[-1] == pytest.approx(ct["first_time_s"] - 1e-4)
    assert "would have to pull" in str(info.value)


def test_leaving_the_profile_domain_stops_and_keeps_rows(paper_model):
    """The issue's own example call: the tibial contact leaves its domain at 0.51 s."""
    res = kneedyn.simulate(paper_model, force=kneedyn.RectangularPulse(60.0, 0.05), moment=None, t_end=0.6, dt=1e-4,
                           stop_flexion_deg=-6.0)
    assert res.status is Status.TIBIA_DOMAIN and res.ok and res.status.at_model_limit
    assert len(res.table) > 4000
    lo, hi = paper_model.tibia_profile.domain
    assert res.table["xpc"].between(lo, hi).all()
    assert "left the tibial profile's domain" in res.message


def test_a_domain_stop_is_named_from_the_models_elements(paper_model):
    """The kernels report a domain stop as the pair and side (info 2 c + side); the facade names it
    from the elements: the knee's profiles keep their statuses, any other profile's names its pair
    (a third pair is no longer reported as the patella: issue 30)."""
    import dataclasses

    from kneedyn.simulate import domain_exit, model_elements

    el = model_elements(paper_model)
    assert domain_exit(el, 0.0) == (Status.FEMUR_DOMAIN, "the femoral contact point left the femoral profile's domain")
    assert domain_exit(el, 1.0)[0] is Status.TIBIA_DOMAIN
    pat = model_elements(kneedyn.load_preset("knee-with-patella"))
    assert [domain_exit(pat, i)[0] for i in (2.0, 3.0)] == [Status.TROCHLEA_DOMAIN, Status.PATELLA_DOMAIN]
    other = dataclasses.replace(el, profiles=(el.profiles[0], dataclasses.replace(el.profiles[1], name="insert")))
    status, text = domain_exit(other, 1.0)
    assert status is Status.CONTACT_DOMAIN and status.at_model_limit and not status.is_error
    assert text == "the contact point of pair 'tibiofemoral' on profile 'insert' left that profile's domain"


def test_newton_failure_is_typed_and_keeps_rows(paper_model):
    newton = kneedyn.NewtonSettings(max_iter=1)
    r = kneedyn.simulate(paper_model, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.1, newton=newton, throw=False)
    assert r.status is Status.NEWTON_FAILED
    assert "did not converge at step" in r.message and "residual" in r.message
    assert len(r.table) >= 1
    # the reported residual is that of the last iterate: with one iteration allowed it is the
    # residual after one Newton update, far below the predictor's but not zero
    import re

    reported = float(re.search(r"largest residual ([0-9.eE+-]+)", r.message).group(1))
    assert 0.0 < reported < 1.0


def test_same_inputs_same_bytes(paper_model, tmp_path):
    pulse = kneedyn.ExpSinePulse(100.0, 0.15)
    paths = []
    for k in range(2):
        r = kneedyn.simulate(paper_model, force=pulse, t_end=0.1)
        paths.append(r.save(tmp_path / f"r{k}.csv"))
        r.save(tmp_path / f"r{k}.parquet")
    assert paths[0].read_bytes() == paths[1].read_bytes()
    assert (tmp_path / "r0.parquet").read_bytes() == (tmp_path / "r1.parquet").read_bytes()


def test_result_files_round_trip_with_metadata(paper_model, tmp_path):
    r = kneedyn.simulate(paper_model, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.05)
    for suffix in (".csv", ".parquet"):
        back = kneedyn.read_result(r.save(tmp_path / f"run{suffix}"))
        np.testing.assert_allclose(back.table["flexion"], r.table["flexion"], rtol=1e-11)
        meta = back.metadata
        assert meta["version"] == kneedyn.__version__
        assert meta["solver"]["dt_s"] == 1e-4 and meta["solver"]["newton"]["rtol"] == 1e-4
        assert meta["model"]["ligaments"]["AC"]["stiffness_N_per_m2"] == 30e6
        assert meta["units"]["F_AC"] == "N" and meta["units"]["flexion"] == "deg"


def test_moment_extends_the_knee(paper_model):
    r = kneedyn.simulate(paper_model, moment=kneedyn.RectangularPulse(5.0, 0.05), t_end=0.05)
    assert r.table["flexion"].iloc[-1] < r.table["flexion"].iloc[0] - 1.0


def test_bad_solver_settings(paper_model):
    with pytest.raises(kneedyn.InputError, match="dt"):
        kneedyn.simulate(paper_model, dt=-1e-4)
    with pytest.raises(kneedyn.InputError, match="t_end"):
        kneedyn.simulate(paper_model, t_end=0.0)


def test_too_many_steps_is_refused_before_allocating(paper_model):
    with pytest.raises(kneedyn.InputError, match="dt: t_end / dt = 600,000,000 steps"):
        kneedyn.simulate(paper_model, t_end=0.6, dt=1e-9)

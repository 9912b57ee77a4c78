"""The three-body knee: framed contact, the knee-with-patella preset against the reference, its
derived outputs against the patella's statics, the studies and the command line."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from typer.testing import CliRunner

import kneedyn
from kneedyn.cli import app
from kneedyn.model.knee import KneeModel
from kneedyn.simulate import SolverSettings, integrate_elements
from kneedyn.solve.result import read_result
from kneedyn.solve.reference import simulate_reference
from kneedyn.studies.patella import kick, quasi_static
from tests.element_cases import FRAME, framed_femur, paper_elements

QUAD = kneedyn.ExpSinePulse(400.0, 0.1)


@pytest.fixture(scope="module")
def knee():
    return kneedyn.load_preset("knee-with-patella")


def test_a_framed_femoral_profile_gives_the_same_motion(paper_model):
    """The paper's knee seen from a frame rotated by 0.3 rad and shifted: every coordinate of the
    run, mapped back, equals the unframed run's (to 1e-10 m and rad: the same equations,
    differently rounded), and so do the contact abscissae; the contact force and the ligament
    forces to 1e-5 of their peaks (the Newton iteration stops at its 0.01 % increment rule, so
    round-off moves the multiplier by more than the coordinates: measured 6e-6)."""
    s = SolverSettings(t_end=0.1, dt=1e-4, stop_flexion_deg=None)
    a = integrate_elements(paper_elements(paper_model), settings=s)
    b = integrate_elements(framed_femur(paper_model), settings=s)
    assert a.rows == b.rows
    ox, oy, phi = FRAME
    c, sn = math.cos(phi), math.sin(phi)
    dx, dy = b.Z[:, 0] - ox, b.Z[:, 1] - oy
    np.testing.assert_allclose(c * dx + sn * dy, a.Z[:, 0], atol=1e-10)
    np.testing.assert_allclose(-sn * dx + c * dy, a.Z[:, 1], atol=1e-10)
    np.testing.assert_allclose(b.Z[:, 2] - phi, a.Z[:, 2], atol=1e-10)
    np.testing.assert_allclose(b.Z[:, 4:], a.Z[:, 4:], atol=1e-10)
    np.testing.assert_allclose(b.Z[:, 3], a.Z[:, 3], atol=1e-5 * np.abs(a.Z[:, 3]).max())
    np.testing.assert_allclose(b.LF, a.LF, atol=1e-5 * np.abs(a.LF).max())


def test_preset_starts_at_rest_with_the_tendon_just_taut(knee):
    el = knee.elements()
    assert [b.name for b in el.bodies] == ["tibia", "patella"]
    assert knee.tendon_slack_length() == pytest.approx(knee.tendon_length(knee.start_pose(), knee.patella.start_pose()))
    assert 0.045 < knee.tendon_slack_length() < 0.055  # about the patella's length (docs/preset-patella.md)
    r = kneedyn.simulate(knee, t_end=0.01)
    assert np.abs(r.table["theta_p"] - r.table["theta_p"].iloc[0]).max() < 1e-12
    assert r.metadata["solver"]["dt_s"] == 1e-5  # the preset's own step


def test_preset_round_trips_through_the_result_metadata(knee):
    again = KneeModel.from_dict(knee.to_dict())
    assert again == knee
    assert again.elements() == knee.elements()


@pytest.fixture(scope="module")
def paired(knee):
    res = kneedyn.simulate(knee, loads=(knee.quadriceps(QUAD),), t_end=0.06)
    ref = simulate_reference(knee, loads=(knee.quadriceps(QUAD),), t_eval=res.table["time"].to_numpy()[::10])
    return res.table.iloc[::10].reset_index(drop=True), ref.table


def test_newmark_agrees_with_the_reference(paired):
    """The reference integrates the tibia in minimal coordinates and the patella in body
    coordinates (its contact by its own closest-point iteration): flexion to 0.005 deg (the
    project's tolerance; measured 1e-5 deg), the patella's angle to 0.02 deg (it rocks at about
    50 Hz, 6,000 deg/s: measured 0.007 deg), the patellofemoral and tendon forces to 0.5 % of
    their peaks (measured 0.01 % and 0.4 %)."""
    a, b = paired
    assert np.abs(a["flexion"] - b["flexion"]).max() <= 0.005
    assert np.abs(a["theta_p"] - b["theta_p"]).max() <= 0.02
    for col in ("N_pf", "F_PT"):
        assert np.abs(a[col] - b[col]).max() <= 5e-3 * np.abs(b[col]).max()


def test_reference_energy_balance(paired):
    _, b = paired
    stored = b["KE"] + b["U_lig"] + b["U_contact"] + b["E_contact"] + b["E_damp"]
    assert np.abs(b["W_ext"] - stored).max() <= 1e-4 * b["W_ext"].abs().max()
    assert b["W_ext"].iloc[-1] > 0.05  # the quadriceps did work


def test_derived_columns_follow_their_definitions(paired, knee):
    """PT_angle, PT_moment_arm and the ratio recomputed here from the poses and the attachment
    points (an independent line of code), at every row."""
    a, _ = paired
    p = knee.patella

    def world(x, y, ang, pt):
        return x + np.cos(ang) * pt[0] - np.sin(ang) * pt[1], y + np.sin(ang) * pt[0] + np.cos(ang) * pt[1]

    al, th = np.radians(a["alpha"]), np.radians(a["theta_p"])
    tx, ty = world(a["x0"], a["y0"], al, p.tendon.tibia)
    px, py = world(a["xp"], a["yp"], th, p.tendon.patella)
    u = np.c_[px - tx, py - ty]
    u /= np.linalg.norm(u, axis=1)[:, None]
    axis = np.c_[-np.sin(al), np.cos(al)]  # the tibia's y' axis in the femur frame
    anterior = np.c_[-np.cos(al), -np.sin(al)]  # -x'
    angle = np.degrees(np.arctan2((u * anterior).sum(1), (u * axis).sum(1)))
    np.testing.assert_allclose(a["PT_angle"], angle, atol=1e-9)
    cy = np.array([knee.femur_profile.evaluate(x)[0] for x in a["xc"]])
    arm = np.abs((tx - a["xc"]) * u[:, 1] - (ty - cy) * u[:, 0])
    np.testing.assert_allclose(np.abs(a["PT_moment_arm"]), arm, atol=1e-12)
    on = a["F_quad"] > 1.0
    np.testing.assert_allclose(a["PT_quad_ratio"][on], (a["F_PT"] / a["F_quad"])[on], rtol=1e-12)
    assert a["PT_quad_ratio"][~on].isna().all()


@pytest.fixture(scope="module")
def statics(knee):
    return quasi_static(knee, [50.0, 30.0, 10.0], 500.0)


def test_quasi_static_patella_obeys_its_statics(statics, knee):
    """At each equilibrium the patella carries three forces (quadriceps, tendon, contact), so
    their moments about the contact point cancel: F_PT / F_Q = d_Q / d_PT, the lines' distances
    from that point, here from the geometry alone; and the force balance closes to 1e-6 N."""
    p = knee.patella
    ox, oy, phi = p.trochlea_frame
    for _, r in statics.iterrows():
        th = math.radians(r["theta_p"])
        al = math.radians(r["alpha"])

        def world(x, y, ang, pt):
            return np.array([x + math.cos(ang) * pt[0] - math.sin(ang) * pt[1], y + math.sin(ang) * pt[0] + math.cos(ang) * pt[1]])

        g = p.trochlea.evaluate(r["uc_pf"])[0]
        contact = np.array([ox + math.cos(phi) * r["uc_pf"] - math.sin(phi) * g, oy + math.sin(phi) * r["uc_pf"] + math.cos(phi) * g])
        base = world(r["xp"], r["yp"], th, p.quadriceps_patella)
        apex = world(r["xp"], r["yp"], th, p.tendon.patella)
        tub = world(r["x0"], r["y0"], al, p.tendon.tibia)

        def distance(a, b):
            u = (b - a) / np.linalg.norm(b - a)
            d = contact - a
            return abs(d[0] * u[1] - d[1] * u[0]), u

        dq, uq = distance(base, np.array(p.quadriceps_femur))
        dt, ut = distance(apex, tub)
        assert r["PT_quad_ratio"] == pytest.approx(dq / dt, rel=1e-6)
        # the contact force closes the balance: F_Q uq + F_PT ut + N n = 0 with |n| = 1
        rest = 500.0 * uq + r["F_PT"] * ut
        assert np.linalg.norm(rest) == pytest.approx(r["N_pf"], rel=1e-6)
        assert r["residual"] < 1e-6


def test_quasi_static_trends(statics):
    """What the model gives (docs/preset-patella.md compares it with in vivo data): the ratio
    rises as the knee extends and passes 1 between 30 and 10 deg; the effective quadriceps moment
    arm rises too."""
    ratio = statics["PT_quad_ratio"].to_numpy()
    assert ratio[0] < ratio[1] < ratio[2] and ratio[0] < 1.0 < ratio[2]
    assert statics["quad_moment_arm"].is_monotonic_increasing
    np.testing.assert_allclose(statics["flexion"], statics["flexion_target"], atol=1e-9)


def test_kick_peaks_grow_with_the_pulse(knee):
    t = kick(knee, [500.0, 1000.0], [0.01])
    assert list(t["amplitude"]) == [500.0, 1000.0]
    assert t["peak_N_pf"].iloc[1] > 1.5 * t["peak_N_pf"].iloc[0] > 0.0
    assert (t["t_peak_N_pf"] <= 0.03).all()


def test_studies_need_a_patella(paper_model):
    with pytest.raises(kneedyn.InputError, match="no patella"):
        quasi_static(paper_model, [30.0])


runner = CliRunner()


def test_cli_runs_the_quadriceps_and_refuses_it_without_a_patella(tmp_path):
    out = tmp_path / "run.parquet"
    r = runner.invoke(app, ["run", "--preset", "knee-with-patella", "--quadriceps-amplitude", "300", "--quadriceps-pulse", "rect",
                            "--quadriceps-duration", "0.05", "--t-end", "0.03", "--out", str(out)])
    assert r.exit_code == 0, r.output
    res = read_result(out)
    assert res.table["F_quad"].max() == pytest.approx(300.0, rel=1e-3)
    assert res.metadata["loads"]["force"]["shape"] == "none"  # the quadriceps drives, no push
    assert "patella" in res.metadata["model"]
    r = runner.invoke(app, ["run", "--preset", "moeinzadeh1983", "--quadriceps-amplitude", "300"])
    assert r.exit_code == 2 and "has no patella" in r.output and "Traceback" not in r.output
    r = runner.invoke(app, ["run", "--preset", "knee-with-patella", "--quadriceps-amplitude", "-5", "--t-end", "0.01"])
    assert r.exit_code == 2 and "--quadriceps-amplitude" in r.output and "can only pull" in r.output


def test_study_commands_write_their_tables(tmp_path):
    r = runner.invoke(app, ["quasi-static", "--flexion", "40,20", "--out", str(tmp_path / "qs.csv")])
    assert r.exit_code == 0, r.output
    import json

    import pandas as pd

    t = pd.read_csv(tmp_path / "qs.csv")
    meta = json.loads((tmp_path / "qs.json").read_text())
    assert list(t["flexion_target"]) == [40.0, 20.0] and meta["units"]["PT_moment_arm"] == "m"
    assert meta["model"]["name"] == "knee-with-patella" and meta["quadriceps_N"] == 500.0
    r = runner.invoke(app, ["kick", "--amplitudes", "500", "--durations", "0.005", "--out", str(tmp_path / "kick.csv")])
    assert r.exit_code == 0, r.output
    assert pd.read_csv(tmp_path / "kick.csv")["peak_N_pf"].iloc[0] > 500.0


def test_a_line_load_on_the_patella_needs_a_patella(paper_model):
    ld = kneedyn.BodyLoad("Q", kneedyn.RectangularPulse(1.0, 0.1), kneedyn.BodyLoadKind.LINE, 1, point=(0.0, 0.0))
    with pytest.raises(kneedyn.InputError, match="acts on the patella"):
        dataclasses.replace(paper_model, loads=(ld,))


def test_a_sweep_drives_the_quadriceps_and_varies_the_patella(tmp_path):
    """A grid over two patellar values with the quadriceps driving, on a real Dask cluster (one
    threaded worker in this process): every row equals simulate's summary of the same model bit
    for bit, the preset's own dt is used, and the patellar outputs and units are recorded."""
    from kneedyn.solve.result import read_metadata
    from kneedyn.studies.parameters import with_values
    from kneedyn.studies.study import Study
    from kneedyn.studies.sweep import read_runs, run_sweep

    study = Study.from_dict({
        "study": {"name": "patella-grid", "model": {"preset": "knee-with-patella"}, "chunk_size": 2},
        "load": {"drive": "quadriceps", "shape": "rect", "amplitude": 800.0, "duration": 0.003},
        "solver": {"t_end": 0.003},
        "design": {"method": "grid"},
        "parameters": {"patella.tendon.tibia_x": {"values": [-0.035, -0.029]}, "patella.mass": {"values": [0.03, 0.045]}},
        "outputs": {"summaries": ["peak_N_pf", "t_peak_N_pf", "peak_F_PT", "peak_F_quad"]},
    })
    assert study.spec.solver.dt == 1e-5
    run_sweep(study, tmp_path, workers=1)
    runs = read_runs(tmp_path)
    assert len(runs) == 4 and runs["ok"].all()
    row = runs.iloc[3]
    model, _ = with_values(knee_model := kneedyn.load_preset("knee-with-patella"), {}, ["patella.tendon.tibia_x", "patella.mass"],
                           [row["patella.tendon.tibia_x"], row["patella.mass"]])
    assert model.patella.tendon.tibia[0] == row["patella.tendon.tibia_x"] != knee_model.patella.tendon.tibia[0]
    direct = kneedyn.simulate(model, loads=(model.quadriceps(kneedyn.RectangularPulse(800.0, 0.003)),), t_end=0.003)
    s = direct.summary()
    assert row["peak_F_PT"] == s["peak_F_PT"] and row["peak_N_pf"] == s["peak_N_pf"] and row["peak_F_quad"] == 800.0
    assert row["t_peak_N_pf"] == s["t_peak_N_pf"] > 0.0
    assert runs["peak_N_pf"].nunique() == 4  # each value moves the transient
    meta = read_metadata(next((tmp_path / "runs").glob("part-*.parquet")))
    assert meta["units"]["patella.mass"] == "kg" and meta["units"]["peak_N_pf"] == "N"


def test_a_quadriceps_study_needs_a_patella():
    from kneedyn.studies.study import Study

    with pytest.raises(kneedyn.InputError, match="no patella"):
        Study.from_dict({"study": {"name": "x"}, "load": {"drive": "quadriceps"},
                         "parameters": {"tibia.mass": {"values": [2.0, 2.4]}}})


def test_verify_passes_on_the_three_body_preset(knee):
    """The issue's acceptance: `kneedyn verify --preset knee-with-patella` (its quick case, the
    quadriceps exp-sine 400 N 0.1 s at the preset's dt = 1e-5 s) passes on flexion, order and
    energy, with the patella model's force tolerance (measured: 7.7e-6 deg, 1.911, 2.6e-6,
    0.48 % and 1.05 %)."""
    from kneedyn.studies.verify import run_verify

    report = run_verify(knee, quick=True)
    (case,) = report["cases"]
    assert report["passed"], case
    assert case["dt_s"] == 1e-5 and case["d_flexion_deg"] <= 0.005 and 1.9 <= case["order"] <= 2.1
    assert report["force_rel_used"] == 0.02

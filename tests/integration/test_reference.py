"""The minimal-coordinate reference solver: closed forms, energy, agreement with Newmark."""

import json
import math

import numpy as np
import pytest
from scipy.integrate import quad
from typer.testing import CliRunner

import kneedyn
from kneedyn.cli import app
from kneedyn.solve.reference import simulate_reference
from kneedyn.studies.verify import Tolerances, check, verify_case

M, H, K, D, A = 2.0, 0.2, 1.0e6, 0.05, 100.0


def sliding_block():
    """A convex tibial cap on a flat femur, pulled along x through its CM by a constant force
    against one horizontal quadratic ligament, also through the CM.

    Nothing turns and the contact force is zero, so the stretch s obeys M s'' = A - K s^2:
    energy gives s_max = sqrt(3 A / K) at t* = integral ds / sqrt(2 (A s - K s^3 / 3) / M).
    """
    flat = kneedyn.PolynomialProfile((0.0, 0.0), (-0.5, 0.5))
    cap = kneedyn.PolynomialProfile((H, 0.0, -5.0), (-0.1, 0.1))
    start = kneedyn.StartContact(0.0, 0.0)
    lig = kneedyn.Ligament("S", K, tibia=(0.0, 0.0), femur=(-D, H))
    return kneedyn.KneeModel("block", kneedyn.Tibia(M, 0.01), flat, cap, (lig,), start)


def closed_form():
    s_max = math.sqrt(3 * A / K)
    t_star, _ = quad(lambda s: 1.0 / math.sqrt(2.0 * (A * s - K * s**3 / 3.0) / M), 0.0, s_max, limit=200)
    return s_max, t_star


@pytest.mark.parametrize("solver", ["reference", "newmark"])
def test_quadratic_spring_closed_form(solver):
    model = sliding_block()
    load = kneedyn.RectangularPulse(A, 1.0)
    s_max, t_star = closed_form()
    if solver == "reference":
        t = simulate_reference(model, force=load, t_eval=np.linspace(0.0, 0.06, 60001)).table
        tol_s, tol_t = 1e-9, 2e-6
    else:
        t = kneedyn.simulate(model, force=load, t_end=0.06, dt=1e-5).table
        tol_s, tol_t = 1e-6, 2e-5  # O(dt^2) at dt = 1e-5, and the grid spacing for the time
    s = t["dL_S"].to_numpy()
    k = int(s.argmax())
    assert s[k] == pytest.approx(s_max, rel=tol_s)  # Newmark: measured 4.5e-8 at dt = 1e-5 (3.4e-7 at 2e-5)
    assert t["time"].iloc[k] == pytest.approx(t_star, abs=tol_t)
    assert np.abs(t["flexion"]).max() < 1e-9
    assert np.abs(t["N"]).max() < 1e-6


def test_reference_energy_balance_is_tight(paper_model):
    t = simulate_reference(paper_model, force=kneedyn.ExpSinePulse(60.0, 0.05), t_end=0.3).table
    err = np.abs(t["W_ext"] - t["KE"] - t["U_lig"]).max() / t["W_ext"].abs().max()
    assert err < 1e-8  # measured 3e-10 at rtol 1e-11


def test_reference_starts_at_the_paper_configuration(paper_model):
    t = simulate_reference(paper_model, t_end=0.01).table
    assert round(t["x0"].iloc[0] * 100, 2) == -20.16
    assert round(t["alpha"].iloc[0], 2) == 234.79
    np.testing.assert_allclose(t["flexion"], t["flexion"].iloc[0], atol=1e-12)


def test_newmark_agrees_with_reference_on_a_paper_case(paper_model):
    row = verify_case(paper_model, "rect 60 N 0.05 s", kneedyn.RectangularPulse(60.0, 0.05))
    checks = check(row, Tolerances())
    assert all(checks.values()), row
    assert row["d_flexion_deg"] < 2e-3


def test_a_check_fails_when_figures_exceed_tolerance():
    row = {"d_flexion_deg": 0.02, "d_N_rel": 1e-4, "d_Flig_rel": 1e-4, "order": 2.0, "energy_rel": 1e-6}
    c = check(row, Tolerances())
    assert c["d_flexion_deg"] is False and c["order"] is True
    assert check({**row, "order": 1.5, "d_flexion_deg": 0.0}, Tolerances())["order"] is False


def test_verify_quick_json_passes():
    res = CliRunner().invoke(app, ["verify", "--quick", "--json"])
    assert res.exit_code == 0, res.output
    report = json.loads(res.output)
    assert report["passed"] and len(report["cases"]) == 2
    for row in report["cases"]:
        assert 1.9 < row["order"] < 2.1


def test_verify_fails_on_a_model_that_is_too_stiff_for_the_step(tmp_path):
    """A user model where dt = 1e-4 s is too coarse: verify must say so (exit 1)."""
    from kneedyn.presets import preset_path

    text = preset_path("moeinzadeh1983").read_text().replace("value = 0.035,", "value = 0.0004,").replace("value = 2.2,", "value = 0.05,")
    f = tmp_path / "light.toml"
    f.write_text(text)
    res = CliRunner().invoke(app, ["verify", "--quick", "--json", "--model", str(f)])
    assert res.exit_code == 1
    assert not json.loads(res.output)["passed"]


def test_blankevoort_spring_closed_form():
    """The sliding cap on a blankevoort1991 spring (no damping): toe region and linear part.

    M s'' = A - F(s) with F the spring; energy gives A s_max = U(s_max) (a root found by brentq)
    and the time to it t* = integral ds / sqrt(2 (A s - U(s)) / M) (quadrature), U the spring's
    closed-form energy: l0 k e^3 / (6 e_t) in the toe, l0 k (e_t^2/6 + (e^2 - e_t^2)/2 - e_t (e - e_t)/2)
    above it. Newmark at dt = 1e-5 and the reference against both.
    """
    from scipy.optimize import brentq

    k, et, l0 = 2000.0, 0.06, D

    def energy(s):
        e = s / l0
        return l0 * k * e**3 / (6 * et) if e < et else l0 * k * (et**2 / 6 + 0.5 * (e**2 - et**2) - 0.5 * et * (e - et))

    s_max = brentq(lambda s: A * s - energy(s), 1e-4, 0.5 * l0)
    t_star, _ = quad(lambda s: 1.0 / math.sqrt(2.0 * (A * s - energy(s)) / M), 0.0, s_max, limit=400,
                     points=[et * l0])
    base = sliding_block()
    lig = kneedyn.Ligament("S", k, tibia=(0.0, 0.0), femur=(-D, H), law=kneedyn.LigamentLaw.BLANKEVOORT1991,
                           transition_strain=et)
    model = base.replace(ligaments=(lig,))
    load = kneedyn.RectangularPulse(A, 1.0)
    assert s_max / l0 > 2 * et  # the motion crosses into the linear part
    t_end = round(2 * t_star / 1e-5) * 1e-5  # a whole number of steps
    ref = simulate_reference(model, force=load, t_eval=np.linspace(0.0, t_end, 40001)).table
    nm = kneedyn.simulate(model, force=load, t_end=t_end, dt=1e-5).table
    for t, rel, atol_t in ((ref, 1e-8, 1.5 * t_end / 40000), (nm, 1e-4, 2e-5)):
        s = t["dL_S"].to_numpy()
        i = int(s.argmax())
        assert s[i] == pytest.approx(s_max, rel=rel)
        assert t["time"].iloc[i] == pytest.approx(t_star, abs=atol_t)


def test_the_reference_table_of_a_compliant_knee_follows_its_integration():
    """The compliant knee in rect 180 N to its -6 deg limit, on Newmark's rows: the reference's
    closest points at the output rows start from each integration piece's start. Searched from
    where the integration had left them, they locked onto a far branch (gaps of 40-160 m, N = 0)
    for every row up to 0.1 s, while the integration itself was right. Every row's gap is now a
    penetration below 1 mm, and N agrees with Newmark's to 1 % of its peak (the impacts at a
    fixed 1e-4 s step: 0.6 %)."""
    m = kneedyn.load_preset("moeinzadeh1983-compliant")
    load = kneedyn.RectangularPulse(180.0, 0.05)
    t = kneedyn.simulate(m, force=load, t_end=0.6, stop_at_turning_point=True).table
    ref = simulate_reference(m, force=load, t_eval=t["time"].to_numpy()).table
    assert ref["gap"].abs().max() < 1e-3
    assert np.abs(t["N"] - ref["N"]).max() <= 0.01 * ref["N"].abs().max()

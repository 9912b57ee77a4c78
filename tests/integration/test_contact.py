"""The compliant (Hertz) contact: the rigid limit, separation and re-contact, energy, and the
model file's ``[contact]`` table."""

from __future__ import annotations

import numpy as np
import pytest

import kneedyn
from kneedyn.errors import InputError
from kneedyn.model.contact import ContactLaw, TibiofemoralContact

PULSE = kneedyn.RectangularPulse(60.0, 0.05)


def hertz(model, k, e=1.5):
    return model.replace(contact=TibiofemoralContact(ContactLaw.HERTZ, k, e))


@pytest.fixture(scope="module")
def rigid(paper_model):
    return kneedyn.simulate(paper_model, PULSE, t_end=0.3, stop_flexion_deg=None)


def test_the_rigid_limit(paper_model, rigid):
    """As K grows the compliant knee approaches the rigid one, up to the time the rigid contact
    first pulls (N < 0 at 0.0358 s: there the compliant bones separate instead). Flexion falls
    about as K^-0.65 (3.5e-2 deg at 1e8 N/m^1.5 to 3.4e-4 at 1e11); the contact impulse
    converges too (N itself rings at the contact's own frequency, undamped)."""
    t_pull = rigid.metadata["contact_tension"]["first_time_s"]
    r = rigid.table[rigid.table["time"] < t_pull]
    d_flex, d_imp = [], []
    for k in (1e8, 1e9, 1e10, 1e11):
        c = kneedyn.simulate(hertz(paper_model, k), PULSE, t_end=0.3, stop_flexion_deg=None).table
        c = c[c["time"] < t_pull]
        d_flex.append(np.abs(c["flexion"] - r["flexion"]).max())
        d_imp.append(abs(np.trapezoid(c["N"], c["time"]) - np.trapezoid(r["N"], r["time"])) / np.trapezoid(r["N"], r["time"]))
    assert all(a > 2 * b for a, b in zip(d_flex, d_flex[1:])), d_flex
    assert d_flex[-1] < 5e-4
    assert all(a > b for a, b in zip(d_imp, d_imp[1:])), d_imp
    assert d_imp[-1] < 1e-2


def test_the_bones_separate_and_meet_again(paper_model):
    res = kneedyn.simulate(hertz(paper_model, 1e10), PULSE, t_end=0.3, stop_flexion_deg=None)
    t = res.table
    assert (t["in_contact"] == (t["gap"] < 0)).all()
    assert (t.loc[t["gap"] > 0.0, "N"] == 0.0).all() and (t["N"] >= 0.0).all()  # unilateral: it never pulls
    apart = t["gap"] > 1e-9  # 1 nm: the start touches to round-off
    first = t["time"][apart].iloc[0]
    assert 0.030 < first < 0.040  # where the rigid contact begins to pull (0.0358 s)
    assert t.loc[t["time"] > first, "in_contact"].astype(bool).any()  # contact again after lifting off
    # energy: the elastic contact stores and returns, across the impacts
    stored = t["KE"] + t["U_lig"] + t["U_contact"]
    assert np.abs(t["W_ext"] - stored).max() <= 2e-3 * np.abs(t["W_ext"]).max()
    assert res.metadata["model"]["contact"] == {"law": "hertz", "stiffness": 1e10, "stiffness_unit": "N/m^1.5",
                                                 "exponent": 1.5}
    assert kneedyn.KneeModel.from_dict(res.metadata["model"]) == hertz(paper_model, 1e10)


def test_the_rigid_preset_records_no_contact_section(rigid):
    assert "contact" not in rigid.metadata["model"] and "gap" not in rigid.table


def test_contact_in_a_model_file(tmp_path):
    from kneedyn.presets import load_model, preset_path

    text = preset_path("moeinzadeh1983").read_text()
    f = tmp_path / "m.toml"
    f.write_text(text + '\n[contact]\nlaw = "hertz"\nstiffness = { value = 1e10, unit = "N/m^1.5", status = "assumed", '
                 'source = "test" }\nexponent = 1.5\n')
    m = load_model(f)
    assert m.contact == TibiofemoralContact(ContactLaw.HERTZ, 1e10, 1.5)
    assert m.provenance["contact.stiffness"]["status"] == "assumed"
    f.write_text(text + '\n[contact]\nlaw = "hertz"\nstiffness = { value = 1e10, unit = "N/m^2" }\n')
    with pytest.raises(InputError, match="contact.stiffness"):
        load_model(f)
    f.write_text(text + '\n[contact]\nlaw = "hertz"\n')
    with pytest.raises(InputError, match="contact.stiffness"):
        load_model(f)
    f.write_text(text + '\n[contact]\nlaw = "sticky"\n')
    with pytest.raises(InputError, match="contact"):
        load_model(f)


@pytest.mark.parametrize("k,e", [(-1.0, 1.5), (float("nan"), 1.5), (1e9, 0.5)])
def test_impossible_contact_parameters(k, e):
    with pytest.raises(InputError, match="contact"):
        TibiofemoralContact(ContactLaw.HERTZ, k, e)


def test_contact_parameters_can_be_varied(paper_model):
    from kneedyn.studies.parameters import base_value, parameter_unit, with_values

    m = hertz(paper_model, 1e10)
    assert base_value(m, {}, "contact.stiffness") == 1e10 and parameter_unit("contact.stiffness", m) == "N/m^exponent"
    assert parameter_unit("contact.stiffness").endswith("or N/m (kelvin-voigt)")  # without a model: every law's unit
    m2, _ = with_values(m, {}, ("contact.stiffness", "contact.exponent"), (2e10, 1.2))
    assert m2.contact == TibiofemoralContact(ContactLaw.HERTZ, 2e10, 1.2) and m.contact.stiffness == 1e10
    with pytest.raises(InputError, match="rigid"):
        base_value(paper_model, {}, "contact.stiffness")


def test_hunt_crossley_damps_the_impacts(paper_model):
    """The damped law dissipates at every impact (E_contact never decreases), the balance holds
    with it, and the re-contact impacts are softer than the undamped law's."""
    k = 1e10
    elastic = kneedyn.simulate(hertz(paper_model, k), PULSE, t_end=0.3, stop_flexion_deg=None).table
    m = paper_model.replace(contact=TibiofemoralContact(ContactLaw.HUNT_CROSSLEY, k, 1.5, 1.0))
    res = kneedyn.simulate(m, PULSE, t_end=0.3, stop_flexion_deg=None)
    t = res.table
    assert (np.diff(t["E_contact"]) >= 0.0).all() and t["E_contact"].iloc[-1] > 1e-3 * t["W_ext"].abs().max()
    stored = t["KE"] + t["U_lig"] + t["U_contact"] + t["E_contact"]
    assert np.abs(t["W_ext"] - stored).max() <= 2e-3 * np.abs(t["W_ext"]).max()
    late = t["time"] > 0.06  # after the first lift-off: the impacts of re-contact
    assert t.loc[late, "N"].max() < 0.8 * elastic.loc[late, "N"].max()
    assert (t["N"] >= 0.0).all()
    assert res.metadata["model"]["contact"]["dissipation_s_per_m"] == 1.0
    assert kneedyn.KneeModel.from_dict(res.metadata["model"]) == m


def test_cli_runs_a_compliant_model_and_verify_says_what_it_covers(tmp_path):
    from typer.testing import CliRunner

    from kneedyn.cli import app
    from kneedyn.presets import preset_path

    f = tmp_path / "m.toml"
    f.write_text(preset_path("moeinzadeh1983").read_text() + '\n[contact]\nlaw = "hunt-crossley"\n'
                 'stiffness = { value = 1e10, unit = "N/m^1.5" }\ndissipation = { value = 1.0, unit = "s/m" }\n')
    out = tmp_path / "r.csv"
    r = CliRunner().invoke(app, ["run", "--model", str(f), "--t-end", "0.1", "--out", str(out)])
    assert r.exit_code == 0, r.output
    back = kneedyn.read_result(out)
    assert {"gap", "in_contact", "U_contact", "E_contact"} <= set(back.table.columns)
    assert back.metadata["units"]["gap"] == "m" and back.metadata["units"]["E_contact"] == "J"
    assert "largest penetration [mm]" in r.output and "share of the run apart" in r.output
    r = CliRunner().invoke(app, ["verify", "--model", str(f), "--quick"])
    assert r.exit_code == 2 and "rigid contact" in r.output and "simulate_reference" in r.output and "Traceback" not in r.output


def _one_dof_restitution(law, e, v0=0.05, k=1e10, mass=1.0):
    """The law's own restitution on a 1-DOF Hertz impact (SciPy, tight tolerances, the law's
    force function itself): m delta'' = -F(delta, delta'), from delta = 0 at approach rate v0."""
    from scipy.integrate import solve_ivp

    from kneedyn.model.contact import damped_hertz_force, restitution_chi

    beta = restitution_chi(law, e) / v0

    def rhs(t, y):
        return [y[1], -damped_hertz_force.py_func(k, 1.5, beta, y[0], y[1])[0] / mass]

    def out(t, y):
        return y[0]
    out.terminal, out.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 1.0), [1e-12, v0], events=out, rtol=1e-10, atol=1e-15, max_step=1e-5)
    return -sol.y_events[0][0][1] / v0


def _knee_restitution(paper_model, law, e):
    """The restitution of the knee's first re-contact impact: -(delta' leaving) / (delta'- arriving)."""
    import math

    from kneedyn.model.contact import contact_rate

    m = paper_model.replace(contact=TibiofemoralContact(law, 1e10, 1.5, restitution=e))
    t = kneedyn.simulate(m, PULSE, t_end=0.07, dt=1e-5, stop_flexion_deg=None).table
    S = m.system()
    rate = np.array([contact_rate(S.prof_c, 0, S.prof_n[0], r.x0, r.y0, r.vx0, r.vy0, math.radians(r.flexion_rate), r.xc)
                     for r in t.itertuples()])
    inside = (t["gap"] < 0).to_numpy()
    starts = np.flatnonzero(inside[1:] & ~inside[:-1]) + 1  # rows where an impact begins
    i = int(starts[t["time"].to_numpy()[starts] > 0.03][0])  # the first re-contact after the lift-off
    j = i + int(np.argmin(inside[i:]))  # the first row after it
    return -rate[j] / rate[i - 1]


@pytest.mark.parametrize("law", [ContactLaw.HUNT_CROSSLEY, ContactLaw.LANKARANI_NIKRAVESH, ContactLaw.FLORES])
def test_restitution_laws(paper_model, law):
    """Each law's 1-DOF restitution for e = 0.7 is that of its derivation: Hunt-Crossley's and
    Lankarani-Nikravesh's above e (0.768, 0.796: their factors hold near e = 1), Flores' close
    to it (0.683). The knee's first re-contact impact (47.8 mm/s, at 0.059 s; dt = 1e-5 s,
    converged: 2.5e-6 s gives the same to 1e-3) follows each law's 1-DOF value to 0.06: the
    ligaments and the tibia's rotation take part of the energy a 1-DOF impact keeps. e = 1 is
    elastic for every law."""
    one = _one_dof_restitution(law, 0.7)
    expected = {ContactLaw.HUNT_CROSSLEY: 0.768, ContactLaw.LANKARANI_NIKRAVESH: 0.796, ContactLaw.FLORES: 0.683}[law]
    assert one == pytest.approx(expected, abs=2e-3)
    assert _one_dof_restitution(law, 1.0) == pytest.approx(1.0, abs=1e-6)
    knee = _knee_restitution(paper_model, law, 0.7)
    assert one - 0.06 <= knee <= one + 0.01, (knee, one)


def test_the_compliant_preset_is_its_data_sheet():
    """moeinzadeh1983-compliant: the stiffness is the elastic-foundation cylinder's,
    w (4/3) k_f sqrt(2R), recomputed here from the sheet's E, nu, h, w and the relative radius of
    the preset's own profiles at its starting contact; under the paper's pulse the cartilage
    stays in the linear range the formula assumes (penetration < 10 % of h, contact half-width
    sqrt(2 R delta) < 0.15 R) and the knee turns within 5 ms of the rigid knee."""
    import math

    m = kneedyn.load_preset("moeinzadeh1983-compliant")
    P = np.polynomial.polynomial

    def convexity(profile, x):
        d1, d2 = P.polyval(x, P.polyder(profile.coefficients)), P.polyval(x, P.polyder(profile.coefficients, 2))
        return -d2 / (1 + d1 * d1) ** 1.5

    E, nu, h, w = 10e6, 0.45, 3e-3, 0.04
    k_f = E * (1 - nu) / ((1 + nu) * (1 - 2 * nu) * h)
    R = 1.0 / (convexity(m.femur_profile, m.start.femur_x) + convexity(m.tibia_profile, m.start.tibia_x))
    assert m.contact.stiffness == pytest.approx(w * 4 / 3 * k_f * math.sqrt(2 * R), rel=1e-4)
    assert m.contact.law == ContactLaw.FLORES and m.provenance["contact.restitution"]["status"] == "assumed"
    res = kneedyn.simulate(m, PULSE, t_end=0.6, stop_at_turning_point=True)
    pen = -res.table["gap"].min()
    assert 0 < pen < 0.1 * h and math.sqrt(2 * R * pen) < 0.15 * R
    rigid = kneedyn.simulate(kneedyn.load_preset("moeinzadeh1983"), PULSE, t_end=0.6, stop_at_turning_point=True)
    assert abs(res.metadata["turning_point"]["time"] - rigid.metadata["turning_point"]["time"]) < 5e-3
    assert res.metadata["warnings"] == []


def test_the_run_figure_shows_the_gap(paper_model):
    from kneedyn.plots.run import run_figure

    res = kneedyn.simulate(hertz(paper_model, 1e10), PULSE, t_end=0.1, stop_flexion_deg=None)
    fig = run_figure(res)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert len(fig.axes) == 5 and any(lab.startswith("gap [mm]") for lab in labels)


@pytest.mark.parametrize("contact", [TibiofemoralContact(ContactLaw.HERTZ, 2e8, 1.5),
                                     TibiofemoralContact(ContactLaw.HUNT_CROSSLEY, 2e8, 1.5, 1.0),
                                     TibiofemoralContact(ContactLaw.FLORES, 2e8, 1.5, restitution=0.7)],
                         ids=lambda c: c.law.key)
def test_compliant_knee_agrees_with_the_body_coordinate_reference(paper_model, contact):
    """The independent check of a compliant contact: the tibia's Newton equations integrated by
    SciPy in body coordinates, with the closest points found by the reference's own Newton
    iteration and each lift-off and impact an event where the integration restarts (sharing only
    the profiles, the applied forces and the law's force function). Through the lift-off at
    0.037 s and the impact at 0.059 s: flexion to the verify tolerance 0.005 deg; before the
    lift-off the contact force to 0.2 % of its peak (the impacts' peaks are where a fixed step of
    1e-4 s and an event-resolved integration differ most)."""
    from kneedyn.solve.reference import simulate_reference

    m = paper_model.replace(contact=contact)
    res = kneedyn.simulate(m, PULSE, t_end=0.1, stop_flexion_deg=None)
    ref = simulate_reference(m, PULSE, t_eval=res.table["time"].to_numpy())
    a, b = res.table, ref.table
    assert ref.metadata["solver"]["pieces"] >= 4  # lift-off and impact were events
    assert np.abs(a["flexion"] - b["flexion"]).max() <= 0.005
    before = a["time"] < 0.035
    assert np.abs(a["N"] - b["N"])[before].max() <= 2e-3 * b["N"][before].max()
    assert np.abs(a["gap"] - b["gap"]).max() <= 5e-6  # m

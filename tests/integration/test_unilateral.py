"""The rigid-unilateral contact: lift-offs and impacts located in time, Newton's impact law, and
agreement with the reference's own event handling."""

from __future__ import annotations

import math

import numpy as np
import pytest

import kneedyn
from kneedyn.errors import InputError
from kneedyn.model.assembly import GROUND, AttachedProfile, Body, ContactPair, Elements
from kneedyn.model.contact import SETTLE_SPEED, ContactLaw, TibiofemoralContact, contact_pose
from kneedyn.model.loads import BodyLoad, RectangularPulse
from kneedyn.model.profiles import PolynomialProfile
from kneedyn.simulate import SolverSettings, integrate_elements

G = 9.81
MASS = 1.5
T_ON, T_OFF = 0.01005, 0.03005  # s: off the grid, so that the stepper steps onto them


def bouncing_body(e: float) -> Elements:
    """A body with a rounded underside (R = 50 mm) resting on a flat femoral profile under
    gravity; an upward push of 3 m g from T_ON to T_OFF throws it, and it falls back: free flight
    under piecewise constant forces, which Newmark's rule integrates exactly."""
    flat = PolynomialProfile((0.0, 0.0), (-0.05, 0.05))
    round_ = PolynomialProfile((0.02, 0.0, -10.0), (-0.03, 0.03))
    c = np.array([[0.0, 0.0, 0.0], [0.02, 0.0, -10.0]])
    pose = contact_pose(c, 0, 2, 1, 3, 0.0, 0.0)
    body = Body("ball", MASS, 2e-4, tuple(float(v) for v in pose), ("x0", "y0", "alpha"), ("vx0", "vy0", "flexion_rate"),
                flexion=True)
    push = BodyLoad("F_up", RectangularPulse(3.0 * MASS * G, T_OFF - T_ON, T_ON), direction=(0.0, -1.0))  # up, body flipped
    pair = ContactPair("tibiofemoral", ContactLaw.RIGID_UNILATERAL, (0, 1), (0.0, 0.0), ("N", "xc", "xpc"), (e, 0.0, 0.0, 0.0))
    return Elements(bodies=(body,), profiles=(AttachedProfile("floor", GROUND, flat), AttachedProfile("ball", 0, round_)),
                    contacts=(pair,), forces=(), loads=(push,), gravity=(0.0, -G))


def closed_form_impacts(e: float):
    """Times [s] and approach speeds [m/s] of the impacts until one ends in contact."""
    v_off = 2.0 * G * (T_OFF - T_ON)  # the push accelerates it at 2 g
    h_off = G * (T_OFF - T_ON) ** 2
    v = math.sqrt(v_off**2 + 2.0 * G * h_off)
    t = T_OFF + (v_off + v) / G
    out = [(t, v)]
    while e * v >= SETTLE_SPEED:
        t, v = t + 2.0 * e * v / G, e * v
        out.append((t, v))
    return out


def assert_bounces(raw, expected, approach_rel: float) -> None:
    """The run ended at its end time with the closed form's events: the lift-off at the push's
    start and each impact to 1e-9 s, the approach speeds to ``approach_rel`` (1e-9 m/s for the
    slow last bounces)."""
    assert raw.status == kneedyn.Status.END_TIME, raw.message
    ev = raw.event_list()
    assert [x["kind"] for x in ev] == ["lift-off"] + ["impact-rebound"] * (len(expected) - 1) + ["impact-contact"]
    assert abs(ev[0]["time_s"] - T_ON) <= 1e-9
    for got, (t, v) in zip(ev[1:], expected):
        assert abs(got["time_s"] - t) <= 1e-9
        assert got["approach_m_per_s"] == pytest.approx(v, rel=approach_rel, abs=1e-9)


@pytest.mark.parametrize("e", [0.0, 0.6])
def test_a_bouncing_body_follows_the_closed_form(e):
    """Lift-off at the push's start, flight, impacts: each event's time to 1e-9 s and its approach
    speed and impulse (1 + e) m v to 1e-9 relative (1e-9 m/s for the slow last bounces); the gap during flight to 1e-12 m; each
    impact dissipates (1 - e^2) m v^2 / 2 and the energy balance closes to 1e-9 J."""
    expected = closed_form_impacts(e)
    t_end = round(expected[-1][0] + 0.02, 4)
    raw = integrate_elements(bouncing_body(e), settings=SolverSettings(t_end=t_end, dt=1e-4, stop_flexion_deg=None))
    assert_bounces(raw, expected, approach_rel=1e-9)
    for got, (_, v) in zip(raw.event_list()[1:], expected):
        e_eff = e if got["kind"] == "impact-rebound" else 0.0
        assert got["impulse_N_s"] == pytest.approx((1 + e_eff) * MASS * v, rel=1e-9, abs=1e-9)
        assert got["dissipated_J"] == pytest.approx(0.5 * (1 - e_eff**2) * MASS * v * v, rel=1e-9)
    tab = raw.table()
    t = tab["time"].to_numpy()
    flight = (t > T_ON) & (t < expected[0][0])
    s = np.where(t < T_OFF, t - T_ON, 0.0)
    tau = t - T_OFF
    gap = np.where(t < T_OFF, G * s**2, G * (T_OFF - T_ON) ** 2 + 2 * G * (T_OFF - T_ON) * tau - 0.5 * G * tau**2)
    assert np.abs(tab["gap"] - gap)[flight].max() <= 1e-12
    assert (tab["N"][flight] == 0.0).all() and (tab["in_contact"][flight] == 0).all()
    assert (tab["in_contact"][t > expected[-1][0]] == 1).all() and (tab["N"][t > expected[-1][0]] > 0).all()
    balance = tab["KE"] + tab["U_grav"] + tab["E_contact"] - tab["W_ext"]
    assert np.abs(balance - balance.iloc[0]).max() <= 1e-9
    # at rest again: N carries the weight (averaged over two rows: the trapezoidal rule's
    # period-2 ripple on the multiplier, excited by the plastic impact)
    assert 0.5 * (tab["N"].iloc[-1] + tab["N"].iloc[-2]) == pytest.approx(MASS * G, rel=1e-6)


def test_before_its_first_lift_off_the_knee_is_the_papers(paper_model):
    """Up to the lift-off the rigid-unilateral knee is the paper's, bit for bit."""
    pulse = kneedyn.RectangularPulse(60.0, 0.05)
    rigid = kneedyn.simulate(paper_model, pulse, t_end=0.05, stop_flexion_deg=None).table
    uni = kneedyn.simulate(paper_model.replace(contact=TibiofemoralContact(ContactLaw.RIGID_UNILATERAL, restitution=0.0)),
                           pulse, t_end=0.05, stop_flexion_deg=None)
    t_off = uni.metadata["contact_events"][0]["time_s"]
    assert 0.0357 < t_off < 0.0359  # where the bilateral contact begins to pull (0.0358 s)
    before = rigid["time"] < t_off - 1e-4
    cols = ["flexion", "x0", "y0", "N", "xc", "xpc", "KE", "U_lig", "W_ext"]
    assert (uni.table.loc[before, cols] == rigid.loc[before, cols]).all().all()


@pytest.mark.parametrize("e", [0.0, 0.5])
@pytest.mark.parametrize("amplitude", [60.0, 180.0])
def test_the_unilateral_knee_agrees_with_the_reference(paper_model, amplitude, e):
    """The reference switches the tibia between minimal coordinates (in contact) and body
    coordinates (apart), with the lift-off (N = 0) and the impact (gap = 0) as events of its own
    integration and the impulse along the normal its own closest-point search finds. Over 0.1 s
    of the paper's rect pulses: the same sequence of events, their times to 3e-5 s (lift-off:
    Newmark's N, a fixed-step value, crosses zero up to 2e-5 s off) and 1e-5 s (impacts), the
    approach speeds to 0.1 %; flexion to verify's 0.005 deg, the gap to 1 um. N to 0.5 % of its
    peak after the trapezoidal rule's period-2 ripple is averaged out ((N_k-1 + 2 N_k + N_k+1)/4):
    the raw N carries it, growing after each impact that ends in contact (docs/model.md)."""
    from kneedyn.solve.reference import simulate_reference

    m = paper_model.replace(contact=TibiofemoralContact(ContactLaw.RIGID_UNILATERAL, restitution=e))
    pulse = kneedyn.RectangularPulse(amplitude, 0.05)
    res = kneedyn.simulate(m, pulse, t_end=0.1, stop_flexion_deg=None)
    ref = simulate_reference(m, pulse, t_eval=res.table["time"].to_numpy())
    ea, eb = res.metadata["contact_events"], ref.metadata["contact_events"]
    assert [x["kind"] for x in ea] == [x["kind"] for x in eb] and len(ea) >= 2
    assert abs(ea[0]["time_s"] - eb[0]["time_s"]) <= 3e-5
    for x, y in zip(ea[1:], eb[1:]):
        assert abs(x["time_s"] - y["time_s"]) <= 1e-5
        assert x["approach_m_per_s"] == pytest.approx(y["approach_m_per_s"], rel=1e-3, abs=2e-5)
    a, b = res.table, ref.table
    assert np.abs(a["flexion"] - b["flexion"]).max() <= 0.005
    assert np.abs(a["gap"] - b["gap"]).max() <= 1e-6
    n = a["N"].to_numpy()
    smooth = (n[:-2] + 2 * n[1:-1] + n[2:]) / 4
    t = a["time"].to_numpy()[1:-1]
    away = np.ones(t.size, dtype=bool)  # rows next to an event, where N jumps, are left out
    for x in ea:
        away &= np.abs(t - x["time_s"]) > 2.5e-4
    assert np.abs(smooth - b["N"].to_numpy()[1:-1])[away].max() <= 5e-3 * b["N"].max()


def test_unilateral_contact_parameters():
    with pytest.raises(InputError, match="restitution 0 <= e <= 1"):
        TibiofemoralContact(ContactLaw.RIGID_UNILATERAL)
    with pytest.raises(InputError, match="restitution 0 <= e <= 1"):
        TibiofemoralContact(ContactLaw.RIGID_UNILATERAL, restitution=1.2)
    with pytest.raises(InputError, match="rigid-unilateral contact has no stiffness"):
        TibiofemoralContact(ContactLaw.RIGID_UNILATERAL, 1e9, restitution=0.5)
    c = TibiofemoralContact(ContactLaw.RIGID_UNILATERAL, restitution=0.3)
    assert c.describe() == {"law": "rigid-unilateral", "restitution": 0.3}


def test_unilateral_contact_in_a_model_file(tmp_path, paper_model):
    """``[contact] law = "rigid-unilateral"`` in a model file; the run's metadata lists the events
    and the separations, and the model round-trips through the result's metadata."""
    from pathlib import Path

    import kneedyn.presets

    text = (Path(kneedyn.presets.__file__).parent / "moeinzadeh1983.toml").read_text()
    f = tmp_path / "uni.toml"
    f.write_text(text + '\n[contact]\nlaw = "rigid-unilateral"\nrestitution = { value = 0.0, unit = "1", status = "assumed", '
                 'source = "plastic impacts" }\n')
    model = kneedyn.load_model(f)
    res = kneedyn.simulate(model, kneedyn.RectangularPulse(60.0, 0.05), t_end=0.1, stop_flexion_deg=None)
    sep = res.metadata["separations"]["tibiofemoral"]
    assert sep["lift_offs"] == 1 and sep["impacts"] == 1 and 0.02 < sep["longest_apart_s"] < 0.03
    assert kneedyn.KneeModel.from_dict(res.metadata["model"]).contact == model.contact
    assert res.metadata["units"]["gap"] == "m" and res.metadata["units"]["E_contact"] == "J"


def test_hertz_impact_closed_form():
    """A body thrown off the flat and pushed back strikes it at v = 0.589 m/s in free flight (no gravity, at 0.08 s): a
    Hertz contact N = K delta^1.5 reaches delta_max = (5 m v^2 / (4 K))^(2/5) and lasts
    t_c = 2 I (5/4)^(2/5) (m^2 / (K^2 v))^(1/5), I = Gamma(7/5) Gamma(1/2) / Gamma(9/10), i.e.
    3.2181 (m^2 / (K^2 v))^(1/5) (the issue's 3.2145 is 0.11 % low); both to 1e-4 relative at
    dt = 1e-6 s (1,200 steps per contact), the crossings of the gap interpolated between rows;
    and the rebound speed is v (an elastic law)."""
    import dataclasses

    from scipy.special import gamma

    k, t_back = 1e9, 0.04
    el = bouncing_body(0.0)
    pair = dataclasses.replace(el.contacts[0], law=ContactLaw.HERTZ, params=(k, 1.5, 0.0, 0.0))
    up = el.loads[0]
    down = BodyLoad("F_down", RectangularPulse(6.0 * MASS * G, T_OFF - T_ON, t_back), direction=(0.0, 1.0))
    el = dataclasses.replace(el, contacts=(pair,), loads=(up, down), gravity=(0.0, 0.0))
    v = 3.0 * G * (T_OFF - T_ON)  # the push's impulse / m; the pull back has twice the impulse
    raw = integrate_elements(el, settings=SolverSettings(t_end=0.09, dt=1e-6, stop_flexion_deg=None))
    tab = raw.table()
    t, gap = tab["time"].to_numpy(), tab["gap"].to_numpy()
    inside = np.flatnonzero((gap < 0.0) & (t > t_back))
    i0, i1 = inside[0], inside[-1]
    t_in = t[i0 - 1] + gap[i0 - 1] / (gap[i0 - 1] - gap[i0]) * (t[i0] - t[i0 - 1])
    t_out = t[i1] + gap[i1] / (gap[i1] - gap[i1 + 1]) * (t[i1 + 1] - t[i1])
    delta_max = (5 * MASS * v * v / (4 * k)) ** 0.4
    coeff = 2 * gamma(1.4) * gamma(0.5) / gamma(0.9) * 1.25**0.4
    assert coeff == pytest.approx(3.2181, abs=1e-4)
    assert -gap.min() == pytest.approx(delta_max, rel=1e-4)
    assert t_out - t_in == pytest.approx(coeff * (MASS**2 / (k * k * v)) ** 0.2, rel=1e-4)
    assert tab["vy0"].iloc[-1] == pytest.approx(v, rel=1e-4)  # flying off at v, away from the flat


def test_cli_runs_the_unilateral_preset_and_lists_its_events(tmp_path):
    import json

    from typer.testing import CliRunner

    from kneedyn.cli import app
    from kneedyn.solve.result import read_metadata

    out = tmp_path / "uni.csv"
    r = CliRunner().invoke(app, ["run", "--preset", "moeinzadeh1983-unilateral", "--t-end", "0.1", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "tibiofemoral: 1 lift-off(s), 1 impact(s), longest spell apart 23.2 ms" in r.output
    meta = read_metadata(out)
    assert [e["kind"] for e in meta["contact_events"]] == ["lift-off", "impact-contact"]
    assert meta["model"]["contact"] == {"law": "rigid-unilateral", "restitution": 0.0}
    json.dumps(meta)  # the metadata is plain JSON


def test_ripple_mean_removes_a_period_two_ripple():
    from kneedyn.solve.result import ripple_mean

    k = np.arange(50, dtype=float)
    trend = 3.0 + 0.5 * k + 0.01 * k**2
    out = ripple_mean(trend + 2.0 * (-1.0) ** k)
    assert np.abs(out[1:-1] - (trend[1:-1] + 0.005)).max() < 1e-12  # a quadratic's mean: + x''/4
    assert ripple_mean(np.array([1.0, 2.0])).tolist() == [1.0, 2.0]


def test_the_contact_comparison_and_its_figure(paper_model):
    """The study's rows say what each contact law did, and the figure has a column per load."""
    from kneedyn.plots.contact import contact_comparison_figure
    from kneedyn.studies.contact_compare import contact_comparison

    uni = paper_model.replace(contact=TibiofemoralContact(ContactLaw.RIGID_UNILATERAL, restitution=0.0))
    table, results = contact_comparison([paper_model, uni], [("rect 60 N", kneedyn.RectangularPulse(60.0, 0.05))], t_end=0.1)
    rigid, lifted = table.iloc[0], table.iloc[1]
    assert rigid["min_N_N"] == pytest.approx(-3.475, abs=1e-3) and rigid["lift_offs"] == 0
    assert lifted["min_N_N"] == 0.0 and lifted["lift_offs"] == 1 and lifted["impacts"] == 1
    assert lifted["longest_apart_ms"] == pytest.approx(23.19, abs=0.01) and 0.11 < lifted["widest_gap_mm"] < 0.13
    fig = contact_comparison_figure(results, ["rect 60 N"])
    assert len(fig.axes) == 2 and fig.axes[0].get_title() == "rect 60 N"


def test_a_sweep_cannot_vary_the_stiffness_of_a_rigid_unilateral_contact(paper_model):
    from kneedyn.studies.parameters import base_value

    uni = paper_model.replace(contact=TibiofemoralContact(ContactLaw.RIGID_UNILATERAL, restitution=0.0))
    with pytest.raises(InputError, match="contact is rigid-unilateral: give it"):
        base_value(uni, {}, "contact.stiffness")


def test_a_sweep_run_of_a_rigid_unilateral_knee():
    """A sweep's run (the worker's function, no cluster) takes a rigid-unilateral model: its
    contact never pulls, so its least N is 0 where the bilateral knee's is -3.5 N."""
    from kneedyn.simulate import SolverSettings
    from kneedyn.studies.sweep import RunSpec, evaluate_run

    model = kneedyn.load_preset("moeinzadeh1983-unilateral")
    rs = RunSpec(model, {"shape": "rect", "amplitude": 60.0, "duration": 0.05}, ("ligaments.AC.stiffness",),
                 SolverSettings(t_end=0.1, stop_flexion_deg=None), "knee", ("min_N", "peak_N"), None)
    row = evaluate_run(rs, 0, np.array([model.ligament("AC").stiffness]))
    assert row["ok"], row["error"]
    assert row["min_N"] == 0.0 and row["peak_N"] > 0.0


def test_restitution_is_a_sweep_parameter(paper_model):
    """``contact.restitution`` [1] varies a rigid-unilateral (or restitution-law) contact's e; the
    bilateral contact has none, and says so."""
    from kneedyn.studies.parameters import base_value, parameter_unit, with_values

    uni = kneedyn.load_preset("moeinzadeh1983-unilateral")
    assert base_value(uni, {}, "contact.restitution") == 0.0 and parameter_unit("contact.restitution") == "1"
    bouncy, _ = with_values(uni, {}, ("contact.restitution",), (0.5,))
    assert bouncy.contact == TibiofemoralContact(ContactLaw.RIGID_UNILATERAL, restitution=0.5)
    with pytest.raises(InputError, match="has no restitution"):
        base_value(paper_model, {}, "contact.restitution")
    with pytest.raises(InputError, match="restitution 0 <= e <= 1"):
        with_values(uni, {}, ("contact.restitution",), (1.5,))


def test_an_adaptive_run_books_an_impacts_loss_on_the_row_after_it():
    """An error-controlled run writes an event's time twice (before, after): the impact's loss
    and the pair's mode change belong to the second row, where the kinetic energy has dropped."""
    m = kneedyn.load_preset("moeinzadeh1983-unilateral")
    r = kneedyn.simulate(m, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.1, adaptive=True)
    t = r.table
    impact = next(e for e in r.metadata["contact_events"] if e["dissipated_J"] > 0)
    rows = np.flatnonzero(np.isclose(t["time"].to_numpy(), impact["time_s"], rtol=0, atol=1e-12))
    assert rows.size == 2
    before, after = rows
    assert t["E_contact"].iloc[before] == t["E_contact"].iloc[before - 1]
    assert t["E_contact"].iloc[after] - t["E_contact"].iloc[before] == pytest.approx(impact["dissipated_J"])
    drop = t["KE"].iloc[before] - t["KE"].iloc[after]
    assert drop == pytest.approx(impact["dissipated_J"], rel=0.05)
    assert t["in_contact"].iloc[before] == 0 and t["in_contact"].iloc[after] == 1


@pytest.mark.parametrize("preset, adaptive", [("moeinzadeh1983-unilateral", False), ("moeinzadeh1983-unilateral", True),
                                              ("moeinzadeh1983-compliant", False)])
def test_a_run_never_writes_its_system(preset, adaptive):
    """The contact modes and impact memories live in the run's state (``RunState``, in its work
    space): after a run with lift-offs and impacts, or a restitution law's remembered impacts,
    every table of the run's System is, byte for byte, the one built from its elements (issue 30)."""
    from kneedyn.model.assembly import build_system
    from kneedyn.simulate import SolverSettings, integrate

    m = kneedyn.load_preset(preset)
    raw = integrate(m, kneedyn.RectangularPulse(180.0, 0.05), settings=SolverSettings(t_end=0.04, adaptive=adaptive))
    if preset.endswith("unilateral"):
        assert (raw.events[:, 1] == 0).any() and raw.contact_modes().any()  # lifted off, and apart at some rows
    else:
        assert raw.contact_memories().max() > 0.0  # an impact remembered
    fresh = build_system(raw.elements)
    for name in type(fresh)._fields:
        ran, built = getattr(raw.system, name), getattr(fresh, name)
        if isinstance(built, np.ndarray):
            assert ran.dtype == built.dtype and ran.tobytes() == built.tobytes(), name
        else:
            assert ran == built, name

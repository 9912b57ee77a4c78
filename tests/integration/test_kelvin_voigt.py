"""The ``kelvin-voigt`` contact law (a linear spring-dashpot penalty, N = max(0, K delta + c delta')):
its force and energy functions, a run's energy balance, the body-coordinate reference, the model
file and the record. The element case ``contact-kelvin-voigt`` (tests/element_cases.py) runs it
through the tangent, initial-state, energy, order and rest tests as well."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

import kneedyn
from kneedyn.errors import InputError
from kneedyn.model.contact import (ContactLaw, TibiofemoralContact, damped_force, elastic_energy, is_damped, is_elastic,
                                   kelvin_voigt_force)

K, C = 2e6, 200.0  # N/m, N s/m: about 0.07 mm of penetration under the paper's pulse, a damping ratio near 0.04
PULSE = kneedyn.RectangularPulse(60.0, 0.05)
CONTACT = f'\n[contact]\nlaw = "kelvin-voigt"\nstiffness = {{ value = {K:g}, unit = "N/m" }}\n' \
          f'damping = {{ value = {C:g}, unit = "N s/m" }}\n'


def _model_file(tmp_path, text=CONTACT):
    from kneedyn.presets import preset_path

    f = tmp_path / "kv.toml"
    f.write_text(preset_path("moeinzadeh1983").read_text() + text)
    return f


@pytest.fixture(scope="module")
def kv_model(tmp_path_factory):
    return kneedyn.load_model(_model_file(tmp_path_factory.mktemp("kv")))


@pytest.fixture(scope="module")
def kv_run(kv_model):
    return kneedyn.simulate(kv_model, PULSE, t_end=0.1, stop_flexion_deg=None)


def test_the_force_is_a_spring_and_a_dashpot_that_never_pulls():
    """N = K delta + c delta' where both are given, the derivatives (K, c) against central
    differences, 0 apart and 0 where the dashpot would pull (K delta + c delta' < 0)."""
    f = kelvin_voigt_force.py_func
    assert f(K, C, 1e-4, 0.3) == (K * 1e-4 + C * 0.3, K, C)
    assert f(K, C, -1e-6, 5.0) == (0.0, 0.0, 0.0)  # apart
    assert f(K, C, 1e-4, -2.0) == (0.0, 0.0, 0.0)  # 200 - 400 < 0: no tension
    d, r, h = 7e-5, -0.2, 1e-9
    n, dn_dd, dn_dr = f(K, C, d, r)
    assert dn_dd == pytest.approx((f(K, C, d + h, r)[0] - f(K, C, d - h, r)[0]) / (2 * h), rel=1e-6)
    assert dn_dr == pytest.approx((f(K, C, d, r + h)[0] - f(K, C, d, r - h)[0]) / (2 * h), rel=1e-6)
    law = int(ContactLaw.KELVIN_VOIGT)
    assert is_damped.py_func(law) and not is_elastic.py_func(law)
    # the dispatch picks it from the row's slots (an exponent, chi and memory it ignores); its other
    # branch, the damped Hertz laws' damped_hertz_force, has no Python wrapper to call from here
    assert damped_force.py_func(law, K, 1.0, C, 0.0, 0.0, d, r) == (n, dn_dd, dn_dr)


def test_the_stored_energy_is_the_springs_integral():
    """U(delta) = K delta^2 / 2 = the integral of the spring's force (the dashpot stores nothing)."""
    law = int(ContactLaw.KELVIN_VOIGT)
    for d in (1e-6, 7e-5, 3e-4):
        u = quad(lambda s: kelvin_voigt_force.py_func(K, C, s, 0.0)[0], 0.0, d)[0]
        assert elastic_energy.py_func(law, K, 1.0, C, d) == pytest.approx(u, rel=1e-12)
    assert elastic_energy.py_func(law, K, 1.0, C, -1e-5) == 0.0


def test_a_run_balances_its_energy(kv_model, kv_run):
    """The paper's pulse on the knee with the law (from a model file): lift-off and re-contact
    impacts, damped. The run's own audit closes (measured 2.9e-6 of the largest energy; its
    tolerance 1e-2, the invariant tests' 1e-4); the dissipated energy never decreases and is
    not negligible; the stored energy is K delta^2 / 2 of the gap column; N >= 0."""
    t = kv_run.table
    audit = kv_run.metadata["energy_audit"]
    assert audit["warnings"] == [] and audit["balance_error"] <= 1e-4 <= audit["tolerance"]
    assert (t["gap"] > 0).any() and (t["gap"] < 0).any()  # it lifts off and touches again
    assert (np.diff(t["E_contact"]) >= 0.0).all() and t["E_contact"].iloc[-1] > 1e-3 * t["W_ext"].abs().max()
    pen = np.maximum(-t["gap"].to_numpy(), 0.0)
    np.testing.assert_allclose(t["U_contact"], 0.5 * K * pen**2, rtol=1e-12, atol=1e-15)
    assert (t["N"] >= 0.0).all()


def test_newmark_agrees_with_the_body_coordinate_reference(kv_model, kv_run):
    """The reference (SciPy DOP853 at rtol 1e-11 in the tibia's body coordinates, lift-offs and
    impacts as events; shares the profiles, the applied forces and the law's force function)
    against the fixed step 1e-4 s. Flexion to verify's tolerance 0.005 deg (measured 1.4e-4);
    the gap to 5e-6 m (4.5e-7). Until the first lift-off the motion is smooth, and N agrees to
    2e-4 of its peak (measured 5e-5), an error that is Newmark's own: halving the step divides it
    by about 4 (measured 4.0). Over the impacts, where the dashpot's force jumps by c delta' at
    touch-down and a fixed step meets it up to a step late, to 1.5 % of the peak (0.63 %;
    first order in the step: 0.32 % at 5e-5 s)."""
    from kneedyn.solve.reference import simulate_reference

    a = kv_run.table
    ref = simulate_reference(kv_model, PULSE, t_eval=a["time"].to_numpy())
    b = ref.table
    assert ref.metadata["solver"]["pieces"] >= 4  # lift-off and impact were events
    lift = a["time"][a["gap"] > 1e-9].iloc[0]  # (the start touches, to round-off)
    before = a["time"] < lift - 1e-3
    peak = b["N"].abs().max()
    assert np.abs(a["flexion"] - b["flexion"]).max() <= 0.005
    assert np.abs(a["gap"] - b["gap"]).max() <= 5e-6
    e1 = np.abs(a["N"] - b["N"])[before].max()
    assert e1 <= 2e-4 * peak
    assert np.abs(a["N"] - b["N"]).max() <= 1.5e-2 * peak
    half = kneedyn.simulate(kv_model, PULSE, t_end=0.1, dt=5e-5, stop_flexion_deg=None).table.iloc[::2].reset_index(drop=True)
    e2 = np.abs(half["N"] - b["N"])[before].max()
    assert 3.0 <= e1 / e2 <= 5.0, (e1, e2)


def test_the_model_file_and_the_record(tmp_path, kv_model, kv_run):
    """The ``[contact]`` table in the law's own units, the record of a result and its inverse;
    a key the law does not have, a misspelt key, a unit of another law and a record's stray key
    are each refused with a sentence naming the field; the sweep paths carry its units."""
    from kneedyn.studies.parameters import parameter_paths

    assert kv_model.contact == TibiofemoralContact(ContactLaw.KELVIN_VOIGT, K, damping=C)
    assert kv_model.contact.params() == (K, 1.0, C, 0.0)
    rec = kv_run.metadata["model"]
    assert rec["contact"] == {"law": "kelvin-voigt", "stiffness": K, "stiffness_unit": "N/m", "damping_N_s_per_m": C}
    assert kneedyn.KneeModel.from_dict(rec) == kv_model
    assert kneedyn.KneeModel.from_dict(kv_model.to_dict()) == kv_model
    assert {k: v for k, v in parameter_paths(kv_model).items() if k.startswith("contact.")} == {
        "contact.stiffness": "N/m", "contact.damping": "N s/m"}
    bad = {'exponent = 1.5\n': ("contact.exponent", "kelvin-voigt contact has no exponent"),
           'dampng = 1.0\n': ("contact.dampng", "unknown field"),
           }
    for extra, (field, words) in bad.items():
        with pytest.raises(InputError, match=words) as exc:
            kneedyn.load_model(_model_file(tmp_path, CONTACT + extra))
        assert exc.value.field == field
    wrong_unit = CONTACT.replace('unit = "N/m" }', 'unit = "N/m^1.5" }')
    with pytest.raises(InputError, match="give the value in N/m") as exc:
        kneedyn.load_model(_model_file(tmp_path, wrong_unit))
    assert exc.value.field == "contact.stiffness"
    with pytest.raises(InputError, match="needs a damping c >= 0 N s/m") as exc:
        kneedyn.load_model(_model_file(tmp_path, CONTACT.replace("damping", "# damping")))
    assert exc.value.field == "contact.damping"
    stray = {**rec, "contact": {**rec["contact"], "exponent": 1.5}}
    with pytest.raises(InputError, match="record has no 'exponent'") as exc:
        kneedyn.KneeModel.from_dict(stray)
    assert exc.value.field == "contact.exponent"

import numpy as np
import pytest

from kneedyn.errors import InputError
from kneedyn.model.ligaments import Ligament, LigamentLaw, law_energy, law_force


def make(k=30e6):
    return Ligament("AC", k, (0.035, 0.213), (-0.032, 0.019))


def test_no_force_in_compression_or_at_slack_length():
    lig = make()
    for L in (0.01, 0.0299, 0.03):
        assert lig.force(L, 0.03) == 0.0
        assert lig.energy(L, 0.03) == 0.0


def test_quadratic_law_value_and_slope():
    lig = make(15e6)
    assert lig.force(0.035, 0.03) == pytest.approx(15e6 * 0.005**2)
    F, dF, dFv = law_force(lig.law, lig.law_parameters()[None, :], 0, 0.035, 0.0, 0.03)
    assert dF == pytest.approx(2 * 15e6 * 0.005)
    assert dFv == 0.0  # the paper's law has no damping


def test_energy_is_the_integral_of_force():
    lig = make()
    par = lig.law_parameters()[None, :]
    L = np.linspace(0.029, 0.036, 7)
    h = 1e-7
    for x in L:
        dU = (law_energy(lig.law, par, 0, x + h, 0.03) - law_energy(lig.law, par, 0, x - h, 0.03)) / (2 * h)
        assert dU == pytest.approx(law_force(lig.law, par, 0, x, 0.0, 0.03)[0], rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("k", [0.0, -1.0, float("nan")])
def test_stiffness_must_be_positive(k):
    with pytest.raises(InputError, match=r"ligaments\.AC\.stiffness"):
        make(k)


def test_reserved_and_bad_names():
    with pytest.raises(InputError, match="reserved"):
        Ligament("ext", 1e6, (0.0, 0.2), (0.0, 0.02))
    with pytest.raises(InputError, match="letters, digits"):
        Ligament("A-C", 1e6, (0.0, 0.2), (0.0, 0.02))


def blank(**kw):
    return Ligament("AC", 5000.0, (0.035, 0.213), (-0.032, 0.019), law=LigamentLaw.BLANKEVOORT1991, **kw)


@pytest.mark.parametrize("eps", [0.0, 0.01, 0.03, 0.059999, 0.06, 0.1])
def test_blankevoort_spring_is_the_toe_and_linear_curve(eps):
    """F = k/(2 e_t) e^2 in the toe region, k (e - e_t/2) above it (Blankevoort et al. 1991), in closed form."""
    lig, l0 = blank(), 0.03
    want = 0.5 * 5000.0 / 0.06 * eps**2 if eps < 0.06 else 5000.0 * (eps - 0.03)
    assert lig.force(l0 * (1 + eps), l0) == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_blankevoort_energy_is_the_integral_and_the_curve_is_c1():
    lig, l0, h = blank(), 0.03, 1e-9
    for eps in (0.02, 0.05999, 0.06, 0.06001, 0.09):
        L = l0 * (1 + eps)
        dU = (lig.energy(L + h, l0) - lig.energy(L - h, l0)) / (2 * h)
        assert dU == pytest.approx(lig.force(L, l0), rel=1e-6)
    below, above = lig.force(l0 * (1 + 0.06 - 1e-9), l0), lig.force(l0 * (1 + 0.06 + 1e-9), l0)
    assert above - below == pytest.approx(5000.0 * 2e-9, rel=1e-3)  # slope k on both sides: no kink


def test_blankevoort_damping_is_phased_in_by_the_quintic_smooth_step():
    """c e' (10 s^3 - 15 s^4 + 6 s^5), s = e / 0.01, only while lengthening; dF/dL' = c w / l0."""
    lig, l0, rate = blank(damping=10.0), 0.03, 0.003  # e' = 0.1 1/s
    par = lig.law_parameters()[None, :]
    spring = blank().force(l0 * 1.005, l0)
    F, dF, dFv = law_force(lig.law, par, 0, l0 * 1.005, rate, l0)  # s = 0.5: w = 0.5
    assert F - spring == pytest.approx(10.0 * 0.1 * 0.5, rel=1e-12)
    assert dFv == pytest.approx(10.0 * 0.5 / l0, rel=1e-12)
    F = law_force(lig.law, par, 0, l0 * 1.0025, rate, l0)[0]  # s = 0.25: w = 0.103515625
    assert F - blank().force(l0 * 1.0025, l0) == pytest.approx(10.0 * 0.1 * 0.103515625, rel=1e-9)
    assert law_force(lig.law, par, 0, l0 * 1.02, rate, l0)[0] - blank().force(l0 * 1.02, l0) == pytest.approx(1.0)
    assert law_force(lig.law, par, 0, l0 * 1.02, -rate, l0)[0] == blank().force(l0 * 1.02, l0)  # shortening: no damping
    assert law_force(lig.law, par, 0, l0 * 0.99, rate, l0)[0] == 0.0  # slack: nothing


@pytest.mark.parametrize("f", [0.0, 50.0, 150.0, 400.0])
def test_slack_length_from_a_reference_force_inverts_the_curve(f):
    for lig in (blank(reference_force=f), Ligament("AC", 30e6, (0.035, 0.213), (-0.032, 0.019), reference_force=f)):
        l0 = lig.slack_from_start(0.031)
        assert lig.force(0.031, l0) == pytest.approx(f, rel=1e-10, abs=1e-9)


def test_one_slack_length_reference_only():
    with pytest.raises(InputError, match="one of reference_strain"):
        blank(prestrain=0.02, slack_length=0.03)
    with pytest.raises(InputError, match="has no damping"):
        Ligament("AC", 30e6, (0.035, 0.213), (-0.032, 0.019), damping=1.0)

import numpy as np
import pytest

from kneedyn.errors import InputError
from kneedyn.model.ligaments import Ligament, law_energy, law_force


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

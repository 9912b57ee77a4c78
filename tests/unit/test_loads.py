import math

import numpy as np
import pytest

import kneedyn
from kneedyn.errors import InputError


def test_rectangular_pulse_eq24():
    p = kneedyn.RectangularPulse(60.0, 0.05)
    assert p(0.0) == 60.0  # H(0) = 1
    assert p(0.025) == 60.0
    assert p(0.05) == 30.0  # mean of the limits at the jump
    assert p(0.0501) == 0.0
    assert p(-0.01) == 0.0


def test_expsine_pulse_eq25():
    p = kneedyn.ExpSinePulse(100.0, 0.15)
    t = 0.06
    assert p(t) == pytest.approx(100.0 * math.exp(-4.73 * (t / 0.15) ** 2) * math.sin(math.pi * t / 0.15), rel=1e-14)
    assert p(0.0) == 0.0
    assert p(0.2) == 0.0


def test_table_interpolates_linearly_and_is_zero_or_holds_outside(tmp_path):
    f = tmp_path / "pulse.csv"
    f.write_text("time_s,force_N\n0,0\n0.01,50\n0.03,10\n")
    p = kneedyn.TabulatedLoad.from_csv(f)
    assert p(0.005) == pytest.approx(25.0)
    assert p(0.02) == pytest.approx(30.0)
    assert p(1.0) == 0.0 and p(0.03) == 5.0  # zero outside: the jump at the end takes the mean of its limits
    np.testing.assert_allclose(p(np.array([0.0, 0.01])), [0.0, 50.0])
    h = kneedyn.TabulatedLoad.from_csv(f, outside="hold")
    assert h(1.0) == 10.0 and h(0.03) == 10.0
    with pytest.raises(InputError, match="outside"):
        kneedyn.TabulatedLoad((0.0, 1.0), (1.0, 1.0), outside="keep")


@pytest.mark.parametrize("text,match", [
    ("t,F\n0,0\n0.01,abc\n", "two numbers"),
    ("t,F\n0,0,1\n0.01,1,2\n", "two columns"),
    ("t,F\n0.01,0\n0.00,1\n", "strictly increasing"),
    ("t,F\n", "no numeric rows"),
    ("t,F\n0,nan\n1,2\n", "finite"),
])
def test_malformed_tables_are_rejected(tmp_path, text, match):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(InputError, match=match):
        kneedyn.TabulatedLoad.from_csv(f)


@pytest.mark.parametrize("duration", [0.0, -0.05, float("inf")])
def test_duration_must_be_positive(duration):
    with pytest.raises(InputError, match=r"load\.duration"):
        kneedyn.RectangularPulse(60.0, duration)

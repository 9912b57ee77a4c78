import numpy as np
import pytest
from numpy.polynomial import polynomial as P

from kneedyn.errors import InputError
from kneedyn.model.profiles import PolynomialProfile, poly_eval


@pytest.mark.parametrize("coeffs", [[0.04014, -0.247621, -6.889185, -270.4456, -8589.942], [0.2, -0.04, 1.07], [1.0, 2.0]])
def test_poly_eval_matches_numpy(coeffs, rng):
    c = np.asarray(coeffs)
    table = np.zeros((2, 6))  # a zero-padded row of the assembly's profile table, not the first
    table[1, : c.size] = c
    for x in rng.uniform(-0.07, 0.06, 20):
        f, d1, d2, d3 = poly_eval(table, 1, c.size, x)
        assert f == pytest.approx(P.polyval(x, c), rel=1e-13, abs=1e-15)
        assert d1 == pytest.approx(P.polyval(x, P.polyder(c, 1)), rel=1e-12, abs=1e-14)
        assert d2 == pytest.approx(P.polyval(x, P.polyder(c, 2)) if len(c) > 2 else 0.0, rel=1e-12, abs=1e-12)
        assert d3 == pytest.approx(P.polyval(x, P.polyder(c, 3)) if len(c) > 3 else 0.0, rel=1e-12, abs=1e-12)


def test_profile_rejects_constant_and_bad_domain():
    with pytest.raises(InputError, match="degree >= 1"):
        PolynomialProfile((1.0,), (-1.0, 1.0))
    with pytest.raises(InputError, match="domain"):
        PolynomialProfile((1.0, 2.0), (1.0, -1.0))


def test_curvature_of_a_parabola_at_vertex():
    p = PolynomialProfile((0.0, 0.0, 2.5), (-1.0, 1.0))
    assert p.curvature(0.0) == pytest.approx(5.0)

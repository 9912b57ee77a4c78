"""Lowest-degree polynomial selection (the paper's profile-fitting routine)."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from numpy.polynomial import polynomial as P
from typer.testing import CliRunner

import kneedyn
from kneedyn.cli import app
from kneedyn.errors import InputError
from kneedyn.fit import fit_profile, fit_profile_csv

FEMUR = [0.04014, -0.247621, -6.889185, -270.4456, -8589.942]
TIBIA = [0.213373, -0.0443, 1.073446]
# the preset's profile domains: the range the contact may use [m]
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
RANGES = {"femur": (FEMUR, -0.065, 0.030, 4), "tibia": (TIBIA, -0.030, 0.050, 2)}


def sample(coeffs, lo, hi, sigma, seed, n=60):
    rng = np.random.default_rng(seed)
    x = np.sort(rng.uniform(lo, hi, n))
    return x, P.polyval(x, coeffs) + rng.normal(0.0, sigma, n)


@pytest.mark.parametrize("sigma", [1e-4, 2e-4, 3e-4])
@pytest.mark.parametrize("bone", ["femur", "tibia"])
def test_recovers_the_papers_degrees_within_the_noise(bone, sigma):
    coeffs, lo, hi, degree = RANGES[bone]
    x, y = sample(coeffs, lo, hi, sigma, seed=11)
    fit = fit_profile(x, y)
    assert fit.degree == degree
    xs = np.linspace(lo, hi, 500)
    assert np.abs(P.polyval(xs, fit.coefficients) - P.polyval(xs, coeffs)).max() < sigma
    assert fit.residual_sd[degree] == pytest.approx(sigma, rel=0.3)


@pytest.mark.parametrize("bone", ["femur", "tibia"])
def test_selection_rate_matches_the_confidence_level(bone):
    """At 95 % the next degree is wrongly accepted in about 5 % of noisy samples."""
    coeffs, lo, hi, degree = RANGES[bone]
    hits = sum(fit_profile(*sample(coeffs, lo, hi, 2e-4, seed)).degree == degree for seed in range(100))
    assert hits >= 88  # binomial(100, 0.95): P(hits < 88) ~ 0.3 %


def test_a_straight_line_is_linear():
    x, y = sample([0.01, 0.3], -0.05, 0.05, 2e-4, seed=3)
    fit = fit_profile(x, y)
    assert fit.degree == 1
    assert fit.comparisons[0].degree == 1 and not fit.comparisons[0].significant
    assert fit.coefficients[1] == pytest.approx(0.3, rel=1e-2)


def test_p_values_agree_with_statsmodels_anova():
    smf = pytest.importorskip("statsmodels.formula.api")
    from statsmodels.stats.anova import anova_lm

    x, y = sample(FEMUR, -0.065, 0.03, 2e-4, seed=5)
    fit = fit_profile(x, y)
    u = (x - x.mean()) / x.std()
    df = pd.DataFrame({"y": y, **{f"u{k}": u**k for k in range(1, 7)}})
    models = {n: smf.ols("y ~ " + " + ".join(f"u{k}" for k in range(1, n + 1)), df).fit() for n in range(1, fit.degree + 2)}
    for c in fit.comparisons:
        table = anova_lm(models[c.degree], models[c.degree + 1])
        assert abs(c.p_value - table["Pr(>F)"].iloc[1]) <= 1e-10
        assert c.f_statistic == pytest.approx(table["F"].iloc[1], rel=1e-7)
        assert c.df_den == int(table["df_resid"].iloc[1])


def test_coefficients_are_in_the_power_basis_of_x():
    x = np.linspace(-0.06, 0.03, 40)
    fit = fit_profile(x, P.polyval(x, FEMUR), max_degree=6)
    np.testing.assert_allclose(fit.coefficients, FEMUR, rtol=1e-6)


@pytest.mark.parametrize("x,y,match", [
    ([0.0, 0.1, 0.2], [0.0, 0.1, 0.3], "at least 4 are needed"),
    ([0.0, 0.1, 0.2, np.nan, 0.4], [0.0, 0.1, 0.2, 0.3, 0.4], "not a finite number"),
    ([0.0, 0.1, 0.1, 0.2, 0.3], [0.0, 0.1, 0.2, 0.3, 0.4], "appears more than once"),
])
def test_bad_points(x, y, match):
    with pytest.raises(InputError, match=match):
        fit_profile(x, y)


def test_few_points_lower_the_degree_cap():
    x = np.linspace(-0.05, 0.05, 6)
    fit = fit_profile(x, P.polyval(x, [0.0, 0.0, 1.0, 50.0]) + np.array([1, -1, 1, -1, 1, -1]) * 1e-9)
    assert fit.max_degree == 3 and fit.notes


def test_csv_without_two_numeric_columns(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("x;y;z\n1;2;3\n")
    with pytest.raises(InputError, match="two columns"):
        fit_profile_csv(f)


def test_cli_fit_profile(tmp_path):
    x, y = sample(TIBIA, -0.03, 0.05, 2e-4, seed=2)
    f = tmp_path / "tib.csv"
    pd.DataFrame({"x_mm": x * 1e3, "y_mm": y * 1e3}).to_csv(f, index=False)
    runner = CliRunner()
    res = runner.invoke(app, ["fit-profile", str(f), "--unit", "mm", "--plot", str(tmp_path / "fit.png")])
    assert res.exit_code == 0, res.output
    assert "chosen" in res.output and (tmp_path / "fit.png").stat().st_size > 10_000
    res = runner.invoke(app, ["fit-profile", str(f), "--unit", "mm", "--json"])
    assert json.loads(res.output)["degree"] == 2
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n1,2\n")
    res = runner.invoke(app, ["fit-profile", str(bad)])
    assert res.exit_code == 2 and "at least 4" in res.output


def test_model_with_digitized_profiles_records_the_fit():
    """The worked example of docs/fit-profile.md: digitize -> fit -> run."""
    model = kneedyn.load_model(EXAMPLES / "fitted_knee.toml")
    assert (model.femur_profile.degree, model.tibia_profile.degree) == (4, 2)
    r = kneedyn.simulate(model, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.3)
    fit = r.metadata["model"]["provenance"]["femur_profile.coefficients"]["fit"]
    assert fit["degree"] == 4 and fit["confidence"] == 0.95
    paper = kneedyn.simulate(kneedyn.load_preset("moeinzadeh1983"), force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.3)
    # 0.2 mm of digitizing noise moves the start by under a degree and the AC peak by a few percent
    assert abs(r.table["flexion"].iloc[0] - paper.table["flexion"].iloc[0]) < 1.0
    assert r.summary()["peak_F_AC"] == pytest.approx(paper.summary()["peak_F_AC"], rel=0.05)


def test_model_profile_needs_one_source():
    import tomllib

    from kneedyn.presets import model_from_dict, preset_path

    d = tomllib.loads(preset_path("moeinzadeh1983").read_text())
    d["femur_profile"]["points"] = "x.csv"
    with pytest.raises(InputError, match="femur_profile: give either coefficients or points"):
        model_from_dict(d)

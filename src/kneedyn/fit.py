"""Articular profiles from digitized points: the paper's lowest-degree polynomial selection.

Moeinzadeh et al. (1983, p. 255) fitted their X-ray points with a routine that first tests
whether the data are linear and then takes the lowest degree n whose (n+1)-st degree model is
not significantly better at the 95 % confidence level. Here each comparison is the
extra-sum-of-squares F test of the nested least-squares fits,

    F = (RSS_n - RSS_{n+1}) / (RSS_{n+1} / (m - n - 2)),   F ~ F(1, m - n - 2),

starting at n = 1 (the linearity test). The fits are computed in a centred and scaled variable
(:meth:`numpy.polynomial.Polynomial.fit`, least squares by SVD) and converted to the plain power
basis of the original variable, ascending, as :class:`~kneedyn.PolynomialProfile` uses.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from numpy.polynomial import Polynomial
from scipy import stats

from .errors import InputError
from .model.profiles import PolynomialProfile
from .tables import read_two_columns

UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}


@dataclass(frozen=True)
class Comparison:
    """Degree n against n + 1."""

    degree: int
    f_statistic: float
    df_num: int
    df_den: int
    p_value: float
    significant: bool  #: the (n+1)-st degree fit is significantly better


@dataclass(frozen=True)
class ProfileFit:
    """Result of :func:`fit_profile` (x, y and coefficients in metres)."""

    degree: int
    coefficients: tuple[float, ...]  #: ascending power basis of x
    confidence: float
    n_points: int
    x_range: tuple[float, float]
    residual_sd: dict[int, float]  #: residual standard deviation [m] of each candidate degree
    rss: dict[int, float]
    comparisons: tuple[Comparison, ...]
    max_degree: int
    notes: tuple[str, ...] = field(default=())

    def profile(self, domain: tuple[float, float] | None = None) -> PolynomialProfile:
        return PolynomialProfile(self.coefficients, domain or self.x_range)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["residual_sd"] = {str(k): v for k, v in self.residual_sd.items()}
        d["rss"] = {str(k): v for k, v in self.rss.items()}
        return d


def _check_points(x: np.ndarray, y: np.ndarray, where: str) -> None:
    if x.ndim != 1 or x.shape != y.shape:
        raise InputError(where, "points must be two equally long 1-D sequences x and y.")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        bad = int(np.flatnonzero(~(np.isfinite(x) & np.isfinite(y)))[0])
        raise InputError(where, f"point {bad + 1} is not a finite number; every x and y must be finite.")
    xs = np.sort(x)
    dup = np.flatnonzero(np.diff(xs) == 0.0)
    if dup.size:
        raise InputError(where, f"x = {xs[dup[0]]:.6g} appears more than once; a profile y = f(x) needs distinct x values.")
    if x.size < 4:
        raise InputError(where, f"{x.size} points cannot test linearity against a quadratic; at least 4 are needed.")


def fit_profile(x, y, confidence: float = 0.95, max_degree: int = 8, where: str = "points") -> ProfileFit:
    """Lowest polynomial degree that adequately represents the points (x [m], y [m]).

    Degree n >= 1 is accepted when the degree n+1 fit is not significantly better at
    ``confidence`` (extra-sum-of-squares F test). ``max_degree`` caps the search; it is lowered
    to m - 3 when there are only m points (each test needs one residual degree of freedom).
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    _check_points(x, y, where)
    if not (0.0 < confidence < 1.0):
        raise InputError("confidence", f"the confidence level must lie between 0 and 1, got {confidence}.")
    if max_degree < 1:
        raise InputError("max_degree", f"the largest degree must be >= 1, got {max_degree}.")
    m = x.size
    notes = []
    top = min(max_degree, m - 3)
    if top < max_degree:
        notes.append(f"max_degree lowered from {max_degree} to {top}: {m} points leave no residual degree of freedom beyond it")
    fits: dict[int, Polynomial] = {}
    rss: dict[int, float] = {}

    def fit(n: int) -> None:  # degrees are fitted as the search reaches them
        if n not in fits:
            p, (resid, _rank, _sv, _rcond) = Polynomial.fit(x, y, n, full=True)
            fits[n] = p
            rss[n] = float(resid[0]) if resid.size else float(np.sum((p(x) - y) ** 2))

    comparisons = []
    chosen = None
    alpha = 1.0 - confidence
    for n in range(1, top + 1):
        fit(n)
        fit(n + 1)
        df_den = m - n - 2
        num = max(rss[n] - rss[n + 1], 0.0)
        if rss[n + 1] > 0.0:
            fstat = num / (rss[n + 1] / df_den)
            pval = float(stats.f.sf(fstat, 1, df_den))
        else:  # an exact fit at n + 1
            fstat, pval = math.inf, 0.0
        sig = pval < alpha
        comparisons.append(Comparison(n, fstat, 1, df_den, pval, sig))
        if not sig:
            chosen = n
            break
    if chosen is None:
        chosen = top
        notes.append(f"every degree up to {top} was significantly improved by the next; degree {top} is the cap, not a selection")
    coeffs = fits[chosen].convert().coef
    coeffs = np.pad(coeffs, (0, chosen + 1 - coeffs.size))
    sd = {n: math.sqrt(rss[n] / (m - n - 1)) if m - n - 1 > 0 else math.nan for n in rss}
    return ProfileFit(
        degree=chosen, coefficients=tuple(float(c) for c in coeffs), confidence=confidence, n_points=m,
        x_range=(float(x.min()), float(x.max())), residual_sd=sd, rss=rss, comparisons=tuple(comparisons),
        max_degree=top, notes=tuple(notes),
    )


def read_points(path: str | Path, unit: str = "m") -> tuple[np.ndarray, np.ndarray]:
    """Digitized (x, y) points from a CSV, converted from ``unit`` (m, cm, mm) to metres."""
    if unit not in UNITS:
        raise InputError("unit", f"the point unit must be one of {', '.join(UNITS)}, got {unit!r}.")
    arr = read_two_columns(path, "(x, y)") * UNITS[unit]
    return arr[:, 0], arr[:, 1]


def fit_profile_csv(path: str | Path, unit: str = "m", confidence: float = 0.95, max_degree: int = 8) -> ProfileFit:
    x, y = read_points(path, unit)
    return fit_profile(x, y, confidence=confidence, max_degree=max_degree, where=str(path))


def plot_fit(fit: ProfileFit, x, y, path: str | Path) -> Path:
    """Points, the chosen polynomial and the residuals [mm]."""
    from .plots.style import SERIES, save, style

    x = np.asarray(x)
    y = np.asarray(y)
    with style() as plt:
        fig, (ax, axr) = plt.subplots(2, 1, figsize=(7, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1.3]})
        xs = np.linspace(x.min(), x.max(), 400)
        p = Polynomial(fit.coefficients)
        ax.plot(x * 1e3, y * 1e3, "o", ms=3.5, color=SERIES[0], label=f"{fit.n_points} digitized points")
        ax.plot(xs * 1e3, p(xs) * 1e3, color=SERIES[1], label=f"degree {fit.degree} (lowest adequate at {fit.confidence:.0%})")
        ax.set_ylabel("y [mm]")
        ax.set_title(f"Profile fit: degree {fit.degree}, residual sd {fit.residual_sd[fit.degree] * 1e3:.3f} mm")
        ax.legend()
        axr.axhline(0.0, color="0.5", lw=0.8)
        axr.plot(x * 1e3, (y - p(x)) * 1e3, "o", ms=3, color=SERIES[2])
        axr.set_xlabel("x [mm]")
        axr.set_ylabel("residual [mm]")
        fig.tight_layout()
        stem = Path(path)
        fmt = stem.suffix.lstrip(".").lower() or "png"
        if fmt not in ("png", "svg", "pdf"):
            raise InputError("--plot", f"the plot file must end in .png, .svg or .pdf, got {stem.name!r}.")
        save(fig, stem.with_suffix(""), formats=(fmt,))
        plt.close(fig)
    return stem

"""One style for every kneedyn figure."""

from __future__ import annotations

from contextlib import contextmanager

LIGAMENT_COLORS = {"AC": "#c0392b", "PC": "#2471a3", "LC": "#229954", "MC": "#b9770e"}
LIGAMENT_NAMES = {"AC": "anterior cruciate", "PC": "posterior cruciate", "LC": "lateral collateral", "MC": "medial collateral"}
SERIES = ["#1b2631", "#c0392b", "#2471a3", "#229954", "#8e44ad", "#b9770e"]

RC = {
    "figure.dpi": 110,
    "savefig.dpi": 150,
    "font.size": 9.5,
    "axes.titlesize": 10,
    "axes.titleweight": "bold",
    "axes.labelsize": 9.5,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "lines.linewidth": 1.6,
    "legend.fontsize": 8.5,
    "legend.frameon": False,
    "svg.hashsalt": "kneedyn",  # reproducible SVG ids
    "svg.fonttype": "none",
}


def ligament_color(name: str, k: int = 0) -> str:
    return LIGAMENT_COLORS.get(name, SERIES[k % len(SERIES)])


@contextmanager
def style():
    from ..extras import require

    matplotlib = require("matplotlib")
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    with plt.rc_context(RC):
        yield plt


def save(fig, stem, formats=("png", "svg")) -> list:
    """Write ``stem.png`` and ``stem.svg`` (reproducibly: no timestamps in the metadata)."""
    from pathlib import Path

    from ..atomic import write_with

    paths = []
    for fmt in formats:
        p = Path(f"{stem}.{fmt}")
        meta = {"Software": None} if fmt == "png" else {"Date": None, "Creator": None}
        write_with(p, lambda tmp, fmt=fmt, meta=meta: fig.savefig(tmp, format=fmt, bbox_inches="tight", metadata=meta))
        paths.append(p)
    return paths

"""Global sensitivity indices (SALib) from a finished sweep directory."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError
from ..tables import read_json
from .sweep import read_runs


def analyze(out_dir: str | Path) -> tuple[pd.DataFrame, list[str]]:
    """Sobol (S1, ST with confidence intervals) or Morris (mu*, sigma) indices of every output.

    Returns the index table (one row per output and parameter) and notes on outputs that could
    not be analysed (failed runs or undefined values, which SALib's estimators cannot take).
    """
    out = Path(out_dir)
    meta_path = out / "study.json"
    if not meta_path.is_file():
        raise InputError(str(out), "not a sweep directory (no study.json).")
    meta = read_json(meta_path, "the sweep's study.json")
    try:
        method = meta["study"]["design"]["method"]
        meta["problem"]
    except (KeyError, TypeError):
        raise InputError(str(meta_path), "the sweep's study.json lacks its design; rerun the sweep.") from None
    if method == "grid":
        raise InputError("design.method", "sensitivity indices need a sobol or morris design, this sweep used a grid.")
    problem = meta["problem"]
    design = pd.read_parquet(out / "design.parquet").sort_values("run_id")
    runs = read_runs(out)
    if len(runs) != len(design):
        raise InputError(str(out), f"the sweep is unfinished: {len(runs)} of {len(design)} runs; run it again with --resume.")
    names = problem["names"]
    X = design[names].to_numpy()
    skip = set(names) | {"run_id", "status", "ok", "error"}
    outputs = [c for c in runs.columns if c not in skip]
    rows, notes = [], []
    d = meta["study"]["design"]
    for col in outputs:
        y = pd.to_numeric(runs[col].astype("float64"), errors="coerce").to_numpy()
        bad = ~np.isfinite(y) | ~runs["ok"].to_numpy()
        if bad.any():
            notes.append(f"{col}: left out, {int(bad.sum())} of {y.size} runs have no value (failed, or e.g. no turning point)")
            continue
        if np.ptp(y) == 0.0:
            notes.append(f"{col}: left out, constant over the design ({y[0]:.6g})")
            continue
        if method == "sobol":
            from ..extras import require

            require("SALib")
            from SALib.analyze import sobol

            res = sobol.analyze(problem, y, calc_second_order=d["calc_second_order"], seed=d["seed"])
            for k, p in enumerate(names):
                rows.append({"output": col, "parameter": p, "S1": res["S1"][k], "S1_conf": res["S1_conf"][k],
                             "ST": res["ST"][k], "ST_conf": res["ST_conf"][k]})
        else:
            from ..extras import require

            require("SALib")
            from SALib.analyze import morris

            res = morris.analyze(problem, X, y, num_levels=d["levels"], seed=d["seed"])
            for k, p in enumerate(names):
                rows.append({"output": col, "parameter": p, "mu": res["mu"][k], "mu_star": res["mu_star"][k],
                             "mu_star_conf": res["mu_star_conf"][k], "sigma": res["sigma"][k]})
    return pd.DataFrame(rows), notes


def study_metadata(out_dir: str | Path) -> dict:
    """The sweep's ``study.json`` (model, solver, design, version)."""
    return read_json(Path(out_dir) / "study.json", "the sweep's study.json")


def plot_indices(table: pd.DataFrame, path: str | Path) -> Path:
    """One bar panel per output: S1 and ST (Sobol) or mu* and sigma (Morris), with confidence."""
    from ..plots.style import SERIES, save, style

    outputs = list(dict.fromkeys(table["output"]))
    sobol = "ST" in table
    with style() as plt:
        ncol = min(3, len(outputs))
        nrow = (len(outputs) + ncol - 1) // ncol
        fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), squeeze=False)
        for ax, name in zip(axes.flat, outputs):
            t = table[table["output"] == name]
            x = np.arange(len(t))
            if sobol:
                ax.bar(x - 0.2, t["S1"], 0.4, yerr=t["S1_conf"], color=SERIES[2], label="first order S1", capsize=2)
                ax.bar(x + 0.2, t["ST"], 0.4, yerr=t["ST_conf"], color=SERIES[1], label="total ST", capsize=2)
                ax.set_ylabel("Sobol index")
            else:
                ax.bar(x - 0.2, t["mu_star"], 0.4, yerr=t["mu_star_conf"], color=SERIES[2], label="mu*", capsize=2)
                ax.bar(x + 0.2, t["sigma"], 0.4, color=SERIES[1], label="sigma")
                ax.set_ylabel("Morris (output units)")
            ax.set_xticks(x, [p.replace("ligaments.", "") for p in t["parameter"]], rotation=45, ha="right", fontsize=7.5)
            ax.set_title(name)
            ax.legend(fontsize=7)
        for ax in list(axes.flat)[len(outputs):]:
            ax.set_visible(False)
        fig.tight_layout()
        p = Path(path)
        save(fig, p.with_suffix(""), formats=(p.suffix.lstrip(".") or "png",))
        plt.close(fig)
    return p

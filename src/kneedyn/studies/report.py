"""``kneedyn paper``: run every case, draw Figs. 3-7, write the reproduction report."""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Callable

import pandas as pd

from .._version import __version__
from ..model.knee import KneeModel
from .parameters import law_paths
from ..atomic import write_text
from ..solve.result import write_csv
from .paper import paper_cases, run_cases, statements, tally

PAPER = ("Moeinzadeh MH, Engin AE, Akkas N (1983). Two-dimensional dynamic modelling of human knee joint. "
         "J Biomech 16(4):253-264.")

_PARAM_ROWS = [
    ("tibia.mass", "tibial mass M", "kg", lambda m: m.tibia.mass),
    ("tibia.inertia", "moment of inertia I", "kg m²", lambda m: m.tibia.inertia),
    ("femur_profile.coefficients", "femoral profile f1 (ascending powers)", "m^(1-k)", lambda m: list(m.femur_profile.coefficients)),
    ("femur_profile.domain", "femoral profile domain", "m", lambda m: list(m.femur_profile.domain)),
    ("tibia_profile.coefficients", "tibial profile f2 (ascending powers)", "m^(1-k)", lambda m: list(m.tibia_profile.coefficients)),
    ("tibia_profile.domain", "tibial profile domain", "m", lambda m: list(m.tibia_profile.domain)),
    ("start.femur_x", "starting femoral contact x_c", "m", lambda m: m.start.femur_x),
    ("start.tibia_x", "starting tibial contact x'_c", "m", lambda m: m.start.tibia_x),
]


def parameter_rows(model: KneeModel) -> list[dict]:
    rows = []
    for key, label, unit, get in _PARAM_ROWS:
        p = model.provenance.get(key, {})
        rows.append({"parameter": label, "value": get(model), "unit": unit, "status": p.get("status", "user"), "source": p.get("source", "")})
    for lig in model.ligaments:  # its law's parameters and the reference it is given (the laws' declarations)
        refs = law_paths(lig, lig.law)
        for fld, label, unit, val in (*((q.file_key, q.symbol or q.name, q.unit, getattr(lig, q.name)) for q in lig.law.parameters),
                                      ("tibia", "tibial attachment (x', y')", "m", list(lig.tibia)),
                                      ("femur", "femoral attachment (x, y)", "m", list(lig.femur)),
                                      *((q.file_key, q.name, q.unit, getattr(lig, q.name)) for q in lig.law.references
                                        if q.name in refs)):
            p = model.provenance.get(f"ligaments.{lig.name}.{fld}", {})
            rows.append({"parameter": f"{lig.name} {label}", "value": val, "unit": unit, "status": p.get("status", "user"), "source": p.get("source", "")})
    return rows


def case_summary(results) -> pd.DataFrame:
    rows = []
    for cid, r in results.items():
        s = r.summary()
        tp = r.metadata.get("turning_point") or {}
        rows.append({"case": cid, "status": r.metadata["status"], "end_time_s": s["end_time"], "end_flexion_deg": s["end_flexion"],
                     "turning_time_s": tp.get("time"), "turning_flexion_deg": tp.get("flexion"),
                     **{k + "_N": v for k, v in s.items() if k.startswith("peak_")}, "min_N_N": s["min_N"]})
    return pd.DataFrame(rows)


def _fmt(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:.6g}" for x in v) + "]"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def write_paper(model: KneeModel, out_dir: str | Path, progress: Callable[[str], None] | None = None) -> dict:
    """Run all cases and write figures (PNG + SVG), ``report.md``, ``report.html``, ``cases.csv``."""
    from ..plots.paper_figures import FIGURES
    from ..plots.style import save

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib.pyplot as plt

    results = run_cases(model, progress=progress)
    figs = {}
    for name, draw in FIGURES.items():
        fig = draw(results)
        figs[name] = {"files": [str(p) for p in save(fig, out / name)], "panels": [ax.get_title() for ax in fig.axes if ax.get_title()]}
        plt.close(fig)
        if progress is not None:
            progress(name)
    rows = statements(model, results)
    summary = case_summary(results)
    params = parameter_rows(model)
    md = _markdown(model, rows, params, summary, figs)
    write_text(out / "report.md", md)
    write_text(out / "report.html", _html(model, rows, params, summary, figs, out))
    meta = {"version": __version__, "model": model.to_dict(), "cases": {k: v.describe() for k, v in paper_cases().items()},
            "solver": next(iter(results.values())).metadata["solver"],  # the same for every case
            "statements": [{"claim": r.claim, "measured": r.measured, "verdict": r.verdict_text} for r in rows]}
    write_text(out / "report.json", json.dumps(meta, indent=2, sort_keys=True))
    write_csv(summary, out / "cases.csv", meta)
    return {"results": results, "statements": rows, "figures": figs, "out": out}


def _markdown(model, rows, params, summary, figs) -> str:
    lines = [f"# Reproduction of Moeinzadeh, Engin & Akkas (1983) with kneedyn {__version__}", "",
             f"Model: `{model.name}`. Every case runs from the paper's starting configuration until 6° of hyperextension, "
             "the turning point of the extension, or 0.6 s (the paper's longest time axis); Newmark average acceleration, "
             "Δt = 1e-4 s, Newton–Raphson to 0.01 % increments. Every verdict below is computed from the simulation data.", "",
             "## The paper's statements", "", "| statement | where | measured | verdict |", "|---|---|---|---|"]
    for r in rows:
        note = f" {r.note}" if r.note else ""
        lines.append(f"| {r.claim} | {r.where} | {r.measured}{note} | **{r.verdict_text}** |")
    lines += ["", f"{tally(rows)}.", "", "## Figures", ""]
    for name in figs:
        lines.append(f"![{name}]({name}.png)")
        lines.append("")
    lines += ["## Cases", "", summary.to_markdown(index=False, floatfmt=".4g"), "",
              "## Parameters and their provenance", "", "| parameter | value | unit | status | source |", "|---|---|---|---|---|"]
    for p in params:
        lines.append(f"| {p['parameter']} | {_fmt(p['value'])} | {p['unit']} | {p['status']} | {p['source']} |")
    lines += ["", "## References", "", f"- {PAPER}", "- kneedyn data sheet (`docs/data-sheet.md` in the kneedyn repository): every value with its status and source.", ""]
    return "\n".join(lines)


def _html(model, rows, params, summary, figs, out: Path) -> str:
    e = html.escape
    css = ("body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;color:#1b2631;line-height:1.45}"
           "table{border-collapse:collapse;font-size:13px;margin:1em 0}td,th{border:1px solid #ccd;padding:4px 7px;vertical-align:top}"
           "th{background:#eef}.ok{color:#1e8449;font-weight:bold}.no{color:#c0392b;font-weight:bold}.info{color:#555}"
           "img{max-width:100%;border:1px solid #eee;margin:.5em 0}")
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>kneedyn reproduction report</title><style>{css}</style></head><body>",
             f"<h1>Reproduction of Moeinzadeh, Engin &amp; Akkas (1983) with kneedyn {e(__version__)}</h1>",
             f"<p>Model <code>{e(model.name)}</code>. Every case runs from the paper's starting configuration until 6° of hyperextension, "
             "the turning point of the extension, or 0.6 s; Newmark average acceleration, Δt = 1e-4 s. Every verdict is computed from the simulation data.</p>",
             "<h2>The paper's statements</h2><table><tr><th>statement</th><th>where</th><th>measured</th><th>verdict</th></tr>"]
    for r in rows:
        cls = {True: "ok", False: "no", None: "info"}[r.verdict]
        parts.append(f"<tr><td>{e(r.claim)}</td><td>{e(r.where)}</td><td>{e(r.measured)}{(' ' + e(r.note)) if r.note else ''}</td>"
                     f"<td class='{cls}'>{e(r.verdict_text)}</td></tr>")
    parts.append("</table><h2>Figures</h2>")
    for name in figs:
        data = base64.b64encode((out / f"{name}.png").read_bytes()).decode()
        parts.append(f"<figure><img alt='{name}' src='data:image/png;base64,{data}'></figure>")
    parts.append("<h2>Cases</h2>" + summary.to_html(index=False, float_format=lambda v: f"{v:.4g}", na_rep="", border=0))
    parts.append("<h2>Parameters and their provenance</h2><table><tr><th>parameter</th><th>value</th><th>unit</th><th>status</th><th>source</th></tr>")
    for p in params:
        parts.append(f"<tr><td>{e(p['parameter'])}</td><td>{e(_fmt(p['value']))}</td><td>{e(p['unit'])}</td><td>{e(p['status'])}</td><td>{e(p['source'])}</td></tr>")
    parts.append(f"</table><h2>References</h2><ul><li>{e(PAPER)}</li><li>Model data sheet: transcriptions, readings and reconstructions.</li></ul></body></html>")
    return "\n".join(parts)

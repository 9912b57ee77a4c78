"""The tibiofemoral contact force of knees that differ only in their contact law, side by side
(:func:`kneedyn.studies.contact_compare.contact_comparison`)."""

from __future__ import annotations

from ..solve.result import ripple_mean
from .style import SERIES, style


def contact_comparison_figure(results: dict, loads: list[str]):
    """For each load (a column; ``results`` by (load, model position), as
    :func:`kneedyn.studies.contact_compare.contact_comparison` gives them): N(t) of every model (top; the bilateral contact's tension shaded)
    and the gap (bottom; > 0 apart, < 0 a compliant contact's overlap), each impact marked. A
    rigid-unilateral N is drawn raw (light) and with the trapezoidal rule's period-2 ripple, which
    its impacts excite, averaged out, (N_k-1 + 2 N_k + N_k+1)/4 (bold)."""
    with style() as plt:
        fig, axes = plt.subplots(2, len(loads), figsize=(5.2 * len(loads), 6.4), sharex="col", squeeze=False,
                                 gridspec_kw={"height_ratios": [2.2, 1.0]})
        for j, lname in enumerate(loads):
            top, bottom = axes[0, j], axes[1, j]
            for k in sorted(j for name, j in results if name == lname):
                res = results[(lname, k)]
                mname = res.metadata["model"]["name"]
                t = res.table
                color = SERIES[(0, 1, 2, 3, 4)[k % 5]]
                label = f"{mname} ({res.metadata['model'].get('contact', {}).get('law', 'rigid')})"
                if res.metadata.get("contact_events"):  # the raw multiplier light, its ripple averaged out bold
                    top.plot(t["time"], t["N"], color=color, lw=0.5, alpha=0.35)
                    label += ", period-2 ripple averaged"
                    top.plot(t["time"], ripple_mean(t["N"].to_numpy()), color=color, lw=1.1, label=label)
                else:
                    top.plot(t["time"], t["N"], color=color, lw=1.1, label=label)
                if "gap" in t:
                    bottom.plot(t["time"], 1e3 * t["gap"], color=color, lw=1.1)
                else:
                    neg = t["N"] < 0
                    top.fill_between(t["time"], t["N"], 0, where=neg, color=color, alpha=0.3, lw=0)
                for e in res.metadata.get("contact_events", []):
                    if e["kind"] != "lift-off":
                        top.axvline(e["time_s"], color=color, lw=0.6, ls=":")
            top.axhline(0.0, color="0.4", lw=0.5)
            bottom.axhline(0.0, color="0.4", lw=0.5)
            top.set(ylabel="contact force N [N]", title=lname)
            bottom.set(xlabel="time [s]", ylabel="gap [mm]")
            top.legend(loc="upper left", bbox_to_anchor=(0.03, 0.99), fontsize=7.5)
        fig.suptitle("one load, three contact laws: shaded, the bilateral contact pulling (N < 0); dotted, impacts",
                     x=0.01, ha="left", fontsize=9.5)
        fig.tight_layout()
    return fig

"""One run at a glance: flexion, ligament forces, contact force, contact points."""

from __future__ import annotations

from ..solve.result import Result
from .style import SERIES, ligament_color, style


def run_figure(result: Result):
    """Four panels: (a) flexion vs time, (b) ligament forces vs time, (c) contact force vs time
    (tension shaded; a compliant contact's gap on a second axis, its lift-offs shaded), (d) femoral
    and tibial contact points vs flexion (flexion decreasing)."""
    t = result.table
    meta = result.metadata
    load = meta["loads"]["force"]
    with style() as plt:
        fig, axes = plt.subplots(2, 2, figsize=(10, 7))
        ax = axes[0, 0]
        ax.plot(t["time"], t["flexion"], color=SERIES[4])
        tp = meta.get("turning_point")
        if tp:
            ax.plot([tp["time"]], [tp["flexion"]], "o", color=SERIES[4], ms=4)
            ax.text(0.5, 0.97, f"turning point: {tp['flexion']:.1f}° at {tp['time']:.3f} s", transform=ax.transAxes,
                    ha="center", va="top", fontsize=8)
        ax.set(xlabel="time [s]", ylabel="flexion angle [deg]", title="(a) flexion")
        ax = axes[0, 1]
        for k, name in enumerate(result.ligament_names):
            ax.plot(t["time"], t[f"F_{name}"], color=ligament_color(name, k), label=name)
        ax.set(xlabel="time [s]", ylabel="ligament force [N]", title="(b) ligament forces")
        ax.legend(loc="best")
        ax = axes[1, 0]
        ax.plot(t["time"], t["N"], color=SERIES[0], label="tibiofemoral N")
        for col, label, color in (("N_pf", "patellofemoral N_pf", SERIES[1]), ("F_PT", "patellar tendon F_PT", SERIES[5]),
                                  ("F_quad", "quadriceps F_quad", SERIES[4])):
            if col in t:  # a knee with a patella: the extensor mechanism's forces beside N
                ax.plot(t["time"], t[col], color=color, lw=1.0, label=label)
        if "N_pf" in t:
            ax.legend(loc="best", fontsize=7)
        neg = t["N"] < 0
        if neg.any():
            ax.fill_between(t["time"], t["N"], 0, where=neg, color=SERIES[1], alpha=0.4, label="tension (N < 0)")
            ax.legend(loc="best")
        if "gap" in t:  # a compliant contact: the gap on a second axis, the lift-offs shaded
            apart = t["gap"] > 1e-9
            ax.fill_between(t["time"], 0, t["N"].max(), where=apart, color=SERIES[2], alpha=0.15, lw=0,
                            label="apart (gap > 0)")
            gx = ax.twinx()
            gx.plot(t["time"], t["gap"] * 1e3, color=SERIES[3], lw=0.8)
            gx.axhline(0.0, color=SERIES[3], lw=0.5, ls=":")
            gx.set_ylabel("gap [mm] (< 0: overlap)", color=SERIES[3])
            ax.legend(loc="upper right")
        ax.set(xlabel="time [s]", ylabel="force [N]", title="(c) contact force" + (" and extensor forces" if "N_pf" in t else ""))
        ax = axes[1, 1]
        ax.plot(t["flexion"], t["xc"] * 1e3, color=SERIES[1], label="femoral xc")
        ax.plot(t["flexion"], t["xpc"] * 1e3, color=SERIES[3], label="tibial x'c")
        ax.invert_xaxis()
        ax.set(xlabel="flexion angle [deg]", ylabel="contact point [mm]", title="(d) contact points")
        ax.legend(loc="best")
        if load.get("shape") == "none" and "F_quad" in meta["loads"]:
            load = meta["loads"]["F_quad"]
            what = "quadriceps " + load.get("shape", "")
        else:
            what = load.get("shape", "")
        if "amplitude" in load:
            what += f" {load['amplitude']:g} N, {load['duration']:g} s"
        fig.suptitle(f"kneedyn {meta.get('version', '')}: {meta['model']['name']}, {what}; {meta['message']}",
                     x=0.01, ha="left", fontsize=9.5)
        fig.tight_layout()
    return fig

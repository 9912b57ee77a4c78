"""The paper's Figs. 3-7 drawn from kneedyn results, in the paper's arrangement."""

from __future__ import annotations

from ..solve.result import Result
from ..paper_cases import AMPLITUDES, DURATIONS, EXPSINE, RECT, case_id
from .style import SERIES, ligament_color, style


def _end_label(ax, t, x, y, text, color, k=0):
    """Mark a curve's end and write ``text`` there; ``k`` staggers labels of curves ending close together."""
    ax.plot([t[x].iloc[-1]], [t[y].iloc[-1]], "o", ms=3.5, color=color)
    ax.annotate(text, (t[x].iloc[-1], t[y].iloc[-1]), textcoords="offset points", xytext=(4, 3 - 10 * (k % 2)),
                fontsize=7.5, color=color)


def fig3(results: dict[str, Result]):
    """Ligament forces vs flexion angle, flexion decreasing left to right (a rect, b exp-sine)."""
    with style() as plt:
        fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), sharey=False)
        for ax, (label, shape) in zip(axes, (("(a) rectangular", RECT), ("(b) exponentially decaying sine", EXPSINE))):
            r = results[case_id(shape, 60.0, 0.05)]
            t = r.table
            for k, name in enumerate(r.ligament_names):
                ax.plot(t["flexion"], t[f"F_{name}"], color=ligament_color(name, k), label=name)
            ax.invert_xaxis()
            ax.set_xlabel("flexion angle [deg]")
            ax.set_ylabel("ligament force [N]")
            ax.set_title(f"{label} pulse, 60 N, 0.05 s")
            _end_label(ax, t, "flexion", "F_AC", f"({t['flexion'].iloc[-1]:.1f}°, t = {t['time'].iloc[-1]:.3f} s)", ligament_color("AC"))
            ax.legend(loc="upper left")
        fig.suptitle("Fig. 3  Ligament forces vs flexion angle", x=0.01, ha="left", fontsize=11)
        fig.tight_layout()
    return fig


def fig4(results: dict[str, Result]):
    """AC (a) and LC (b) force vs time, rectangular 60 N pulses of 0.05, 0.10, 0.15 s."""
    with style() as plt:
        fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
        for ax, (label, name) in zip(axes, (("(a) anterior cruciate", "AC"), ("(b) lateral collateral", "LC"))):
            for k, dur in enumerate(DURATIONS):
                t = results[case_id(RECT, 60.0, dur)].table
                ax.plot(t["time"], t[f"F_{name}"], color=SERIES[k], label=f"t0 = {dur:.2f} s")
                _end_label(ax, t, "time", f"F_{name}", f"({t['flexion'].iloc[-1]:.1f}°)", SERIES[k])
            ax.set_xlabel("time [s]")
            ax.set_ylabel(f"{name} force [N]")
            ax.set_title(f"{label} ligament")
            ax.legend(loc="upper left")
        fig.suptitle("Fig. 4  Ligament force vs time, rectangular pulses of 60 N (flexion at the end in parentheses)", x=0.01, ha="left", fontsize=11)
        fig.tight_layout()
    return fig


def fig5(results: dict[str, Result]):
    """Contact force vs time: (a, b) 60 N, three durations; (c, d) 0.05 s, five amplitudes."""
    with style() as plt:
        fig, axes = plt.subplots(2, 2, figsize=(10, 7.5))
        panels = [
            ("(a) rectangular, 60 N", [(f"t0 = {d:.2f} s", case_id(RECT, 60.0, d)) for d in DURATIONS], 0.24),
            ("(b) exp-sine, 60 N", [(f"t0 = {d:.2f} s", case_id(EXPSINE, 60.0, d)) for d in DURATIONS], 0.5),
            ("(c) rectangular, 0.05 s", [(f"A = {a:g} N", case_id(RECT, a, 0.05)) for a in AMPLITUDES], 0.6),
            ("(d) exp-sine, 0.05 s", [(f"A = {a:g} N", case_id(EXPSINE, a, 0.05)) for a in AMPLITUDES], 0.6),
        ]
        for ax, (title, series, t_axis) in zip(axes.flat, panels):
            for k, (label, cid) in enumerate(series):
                t = results[cid].table
                ax.plot(t["time"], t["N"], color=SERIES[k], label=label)
                _end_label(ax, t, "time", "N", f"({t['flexion'].iloc[-1]:.1f}°)", SERIES[k], k)
            ax.set_xlim(0, max(t_axis, max(results[c].table["time"].iloc[-1] for _, c in series) * 1.05))
            ax.set_xlabel("time [s]")
            ax.set_ylabel("contact force N [N]")
            ax.set_title(title)
            ax.legend(loc="best")
        fig.suptitle("Fig. 5  Contact force vs time (flexion at the end in parentheses)", x=0.01, ha="left", fontsize=11)
        fig.tight_layout()
    return fig


def fig6(results: dict[str, Result]):
    """Femoral and tibial contact points vs flexion (a rect, b exp-sine, 60 N, 0.05 s)."""
    with style() as plt:
        fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex="col")
        for col, (label, shape) in enumerate((("(a) rectangular", RECT), ("(b) exp-sine", EXPSINE))):
            t = results[case_id(shape, 60.0, 0.05)].table
            for row, (col_name, what, color) in enumerate((("xpc", "tibial contact point x'c", SERIES[2]), ("xc", "femoral contact point xc", SERIES[1]))):
                ax = axes[row, col]
                tt = t.assign(mm=t[col_name] * 1e3)
                ax.plot(tt["flexion"], tt["mm"], color=color)
                _end_label(ax, tt, "flexion", "mm", f"(t = {t['time'].iloc[-1]:.3f} s)", color)
                ax.set_ylabel(f"{what} [mm]")
                if row == 0:
                    ax.set_title(f"{label} pulse, 60 N, 0.05 s")
                else:
                    ax.set_xlabel("flexion angle [deg]")
            axes[0, col].invert_xaxis()  # shared with the lower panel
        fig.suptitle("Fig. 6  Contact points vs flexion angle (elapsed time at the end in parentheses)", x=0.01, ha="left", fontsize=11)
        fig.tight_layout()
    return fig


def fig7(results: dict[str, Result]):
    """x0, y0, x_c, x'_c and flexion vs time: (a) rect 20 N 0.15 s, (b) exp-sine 100 N 0.15 s."""
    with style() as plt:
        fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex="col")
        for col, (label, cid) in enumerate((("(a) rectangular, 20 N, 0.15 s", case_id(RECT, 20.0, 0.15)),
                                            ("(b) exp-sine, 100 N, 0.15 s", case_id(EXPSINE, 100.0, 0.15)))):
            t = results[cid].table
            ax = axes[0, col]
            ax.plot(t["time"], t["x0"] * 1e3, color=SERIES[0], label="x0")
            ax.plot(t["time"], t["y0"] * 1e3, color=SERIES[2], label="y0")
            ax.set_ylabel("tibial CM [mm]")
            ax.set_title(label)
            ax.legend(loc="best")
            ax = axes[1, col]
            ax.plot(t["time"], t["xc"] * 1e3, color=SERIES[1], label="xc (femur)")
            ax.plot(t["time"], t["xpc"] * 1e3, color=SERIES[3], label="x'c (tibia)")
            ax.set_ylabel("contact point [mm]")
            ax.legend(loc="best")
            ax = axes[2, col]
            ax.plot(t["time"], t["flexion"], color=SERIES[4])
            ax.set_ylabel("flexion angle [deg]")
            ax.set_xlabel("time [s]")
        fig.suptitle("Fig. 7  Tibial centre of mass, contact points and flexion vs time", x=0.01, ha="left", fontsize=11)
        fig.tight_layout()
    return fig


def knee(results: dict[str, Result]):
    """The model as kneedyn draws it (cf. the paper's Figs. 1-2): rect 60 N, 0.05 s at the start,
    mid-way and at the turning point."""
    from ..model.knee import KneeModel
    from .knee import snapshots

    r = results[case_id(RECT, 60.0, 0.05)]
    t = r.table
    fig = snapshots(KneeModel.from_dict(r.metadata["model"]), t, [0, len(t) // 2, len(t) - 1],
                    ["(a) start", "(b) mid-extension", "(c) turning point"])
    fig.suptitle("The knee model: profiles, ligaments (width ~ force, dashed when slack), contact point and normal "
                 "(rectangular 60 N, 0.05 s)", x=0.01, ha="left", fontsize=10.5)
    fig.tight_layout()
    return fig


FIGURES = {"knee": knee, "fig3": fig3, "fig4": fig4, "fig5": fig5, "fig6": fig6, "fig7": fig7}

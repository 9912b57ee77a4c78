"""Figures of the three-body knee: the quasi-static extensor mechanics against in vivo data, the
kick study, and a quadriceps-driven run."""

from __future__ import annotations

from .style import SERIES, style

#: in vivo figures the quasi-static figure is drawn against (docs/preset-patella.md has the sources)
IN_VIVO = {
    # Sheehan et al., PMC4662057: 40 asymptomatic subjects, dynamic cine-PC MRI, knee extension
    "ratio_above_one_max_flexion_deg": 20.0,
    "eqma_mm": {"females": ((50.0, 32.9), (10.0, 45.5)), "males": ((50.0, 31.5), (10.0, 47.1))},
    # PMC2753825: 34 subjects, fast-PC MRI: "the moment arm increased from 20 mm to 50 mm during knee extension"
    "pt_moment_arm_mm": (20.0, 50.0),
    # PMC1945121: 11 subjects, lunge: the tendon points anteriorly below 60 deg of flexion, posteriorly above
    "pt_angle_zero_flexion_deg": 60.0,
}


def quasi_static_figure(table, quadriceps_N: float):
    """Four panels against flexion: tendon-to-quadriceps force ratio, effective quadriceps moment
    arm, patellar tendon moment arm and angle, each with the in vivo figures it is compared to."""
    f = table["flexion"].to_numpy()
    with style() as plt:
        fig, axes = plt.subplots(2, 2, figsize=(9.0, 6.6), sharex=True)
        ax = axes[0, 0]
        ax.plot(f, table["PT_quad_ratio"], "o-", color=SERIES[0], label="model")
        ax.axhline(1.0, color="0.5", lw=0.8)
        lim = IN_VIVO["ratio_above_one_max_flexion_deg"]
        ax.axvspan(min(f.min(), 0.0), lim, color=SERIES[2], alpha=0.12, label=f"in vivo: ratio > 1 at flexion ≤ {lim:g}°")
        ax.set_ylabel("F_PT / F_quadriceps [1]")
        ax.set_title("tendon-to-quadriceps force ratio")
        ax.legend(loc="lower left")
        ax = axes[0, 1]
        ax.plot(f, 1e3 * table["quad_moment_arm"], "o-", color=SERIES[0], label="model")
        for k, (who, ((f0, m0), (f1, m1))) in enumerate(IN_VIVO["eqma_mm"].items()):
            ax.plot([f0, f1], [m0, m1], "--", color=SERIES[2 + k], label=f"in vivo, {who} (trend, 50°–10°)")
        ax.set_ylabel("effective quadriceps moment arm [mm]")
        ax.set_title("extending moment per newton of quadriceps")
        ax.legend(loc="lower left")
        ax = axes[1, 0]
        ax.plot(f, 1e3 * table["PT_moment_arm"], "o-", color=SERIES[0], label="model (about the contact point)")
        lo, hi = IN_VIVO["pt_moment_arm_mm"]
        ax.axhspan(lo, hi, color=SERIES[2], alpha=0.12, label=f"in vivo: {lo:g} → {hi:g} mm during extension")
        ax.set_ylabel("patellar tendon moment arm [mm]")
        ax.set_xlabel("flexion [deg]")
        ax.set_title("patellar tendon moment arm")
        ax.legend(loc="lower left")
        ax = axes[1, 1]
        ax.plot(f, table["PT_angle"], "o-", color=SERIES[0], label="model")
        ax.axhline(0.0, color="0.5", lw=0.8)
        z = IN_VIVO["pt_angle_zero_flexion_deg"]
        ax.axvline(z, color=SERIES[2], ls="--", label=f"in vivo: > 0 below {z:g}°, < 0 above")
        ax.set_ylabel("patellar tendon angle [deg] (> 0: anterior)")
        ax.set_xlabel("flexion [deg]")
        ax.set_title("patellar tendon angle to the tibial axis")
        ax.legend(loc="lower left")
        fig.suptitle(f"quasi-static knee, {quadriceps_N:g} N of quadriceps force", x=0.01, ha="left")
        fig.tight_layout()
    return fig


def kick_figure(table):
    """Peak patellofemoral contact force against the quadriceps pulse amplitude, one line per
    duration; and the same peak per newton of quadriceps force."""
    with style() as plt:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(9.0, 3.8))
        marks = ("o", "s", "^", "D", "v", "P")
        dashes = ("-", "--", "-.", ":")
        for k, (d, g) in enumerate(table.groupby("duration")):
            g = g.sort_values("amplitude")
            # marker, dash and width differ per duration: lines that coincide stay visible
            style_k = dict(color=SERIES[k % len(SERIES)], marker=marks[k % len(marks)], ls=dashes[k % len(dashes)],
                           lw=2.4 - 0.4 * (k % 4), ms=7 - k % 4, mfc="none", label=f"{1e3 * d:g} ms")
            a1.plot(g["amplitude"], g["peak_N_pf"], **style_k)
            a2.plot(g["amplitude"], g["peak_N_pf_per_quad"], **style_k)
        a1.set_xlabel("quadriceps pulse amplitude [N]")
        a1.set_ylabel("peak patellofemoral force [N]")
        a1.set_title("kick: transient patellofemoral force")
        a1.legend(title="pulse duration")
        a2.set_xlabel("quadriceps pulse amplitude [N]")
        a2.set_ylabel("peak patellofemoral force / amplitude [1]")
        a2.set_title("per newton of quadriceps")
        fig.tight_layout()
    return fig


def patella_run_figure(result):
    """A quadriceps-driven run: forces of the extensor mechanism, flexion and the patella's angle."""
    t = result.table
    time = t["time"].to_numpy() * 1e3
    with style() as plt:
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(8.0, 6.0), sharex=True)
        a1.plot(time, t["F_quad"], color=SERIES[4], label="quadriceps")
        a1.plot(time, t["F_PT"], color=SERIES[5], label="patellar tendon")
        a1.plot(time, t["N_pf"], color=SERIES[0], label="patellofemoral contact")
        a1.plot(time, t["N"], color=SERIES[2], label="tibiofemoral contact")
        a1.set_ylabel("force [N]")
        a1.legend(loc="upper right")
        a2.plot(time, t["flexion"], color=SERIES[0], label="flexion")
        a2.set_ylabel("flexion [deg]")
        b = a2.twinx()
        b.plot(time, t["theta_p"] - 90.0, color=SERIES[5], lw=1.0, label="patella angle − 90°")
        b.set_ylabel("patella angle − 90° [deg]")
        a2.set_xlabel("time [ms]")
        lines = a2.get_lines() + b.get_lines()
        a2.legend(lines, [ln.get_label() for ln in lines], loc="upper right")
        fig.tight_layout()
    return fig


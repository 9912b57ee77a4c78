"""The figures and tables of docs/lenhart2015.md and docs/preset-lenhart2015.md: the lenhart2015 knee
imported from its .osim, its sections and fitted profiles, and the quasi-static extensor mechanics
of lenhart2015-sagittal and knee-with-patella side by side with published measurements.

    python examples/lenhart2015_study.py    # writes docs/figures/lenhart2015-*.png, prints the tables
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.polynomial import Polynomial

import kneedyn
from kneedyn.errors import KneedynError
from kneedyn.osim_import import import_opensim, read_path_lengths
from kneedyn.plots.patella import IN_VIVO
from kneedyn.plots.style import SERIES, save, style
from kneedyn.studies.patella import drawer, quasi_static

FIG = Path(__file__).resolve().parents[1] / "docs" / "figures"
OSIM = resources.files("kneedyn") / "data" / "lenhart2015" / "lenhart2015.osim"
ANGLES = [float(a) for a in range(0, 100, 10)]
GROUP_COLOURS = {"ACL": "tab:red", "PCL": "tab:purple", "MCL": "tab:olive", "LCL": "tab:brown", "other": "0.6"}


def sections_figure(res):
    """The sagittal knee at the default pose: the section points and their fitted profiles (femur
    frame, mm), the ligaments by group, the patellar tendon and the quadriceps line; and each fit's
    residuals."""
    rep = res.report
    cx, cy = rep["tibia_com_m"]
    px, py = rep["patella_com_m"]
    prof = {p.name: p for p in res.profiles}
    model = kneedyn.load_preset("lenhart2015-sagittal")

    def tib2fem(x, y):  # tibia (x', y') -> femur (x, y), the default pose
        return cx - np.asarray(x), -(cy + np.asarray(y))

    def pat2fem(x, y):  # patella (x'', y'') -> femur, theta_p = 90 deg
        return px - np.asarray(y), -py + np.asarray(x)

    def tro2fem(u, w):  # trochlea frame (origin 0, -90 deg): x = w, y = -u
        return np.asarray(w), -np.asarray(u)

    maps = {"femur_profile": lambda x, y: (x, y), "tibia_profile": tib2fem, "patella.trochlea": tro2fem, "patella.profile": pat2fem}
    with style() as plt:
        fig, (ax, axr) = plt.subplots(1, 2, figsize=(11.0, 5.6), gridspec_kw={"width_ratios": [1.5, 1.0]})
        for k, (name, p) in enumerate(prof.items()):
            xs = np.linspace(*p.domain, 300)
            fx, fy = maps[name](p.x, p.y)
            gx, gy = maps[name](xs, Polynomial(p.coefficients)(xs))
            ax.plot(1e3 * fx, 1e3 * fy, ".", ms=3, color=SERIES[k], alpha=0.6)
            ax.plot(1e3 * gx, 1e3 * gy, "-", lw=1.4, color=SERIES[k], label=f"{name}: degree {p.degree}, sd {1e3 * p.residual_sd:.3f} mm")
            axr.plot(1e3 * p.x, 1e3 * (p.y - Polynomial(p.coefficients)(p.x)), ".-", ms=3, lw=0.6, color=SERIES[k], label=name)
        seen = set()
        for lig in model.ligaments:
            tx, ty = tib2fem(lig.tibia[0], lig.tibia[1])
            grp = lig.bundle if lig.bundle in GROUP_COLOURS else "other"
            ax.plot([1e3 * lig.femur[0], 1e3 * tx], [1e3 * lig.femur[1], 1e3 * ty], "-", lw=0.6, color=GROUP_COLOURS[grp],
                    label=None if grp in seen else f"{grp} bundles")
            seen.add(grp)
        pt = model.patella.tendon
        ax.plot(*[1e3 * np.array(v) for v in zip(pat2fem(*pt.patella), tib2fem(*pt.tibia))], "-", lw=2.0, color="k",
                label="patellar tendon (6 bundles merged)")
        qp = pat2fem(*model.patella.quadriceps_patella)
        qf = model.patella.quadriceps_femur
        ax.plot([1e3 * qp[0], 1e3 * qf[0]], [1e3 * qp[1], 1e3 * qf[1]], "--", lw=1.2, color="k", label="quadriceps line")
        ax.set_xlim(-60, 110)
        ax.set_ylim(120, -60)  # the femur frame's y points distally: draw it downward
        ax.set_aspect("equal")
        ax.set_xlabel("x [mm] (anterior)")
        ax.set_ylabel("y [mm] (distal)")
        ax.set_title("lenhart2015-sagittal at the default pose (femur frame)")
        ax.legend(fontsize=7, loc="lower left")
        axr.axhline(0.0, color="0.5", lw=0.8)
        axr.set_xlabel("abscissa of the profile's own frame [mm]")
        axr.set_ylabel("section point - fitted polynomial [mm]")
        axr.set_title("residuals of the F-test fits")
        axr.legend(fontsize=8)
        fig.tight_layout()
    return fig


def quasi_static_table(name: str) -> pd.DataFrame:
    """The equilibria at ANGLES that the preset reaches (each solved from the nearest one reached)."""
    knee = kneedyn.load_preset(name)
    rows = []
    for a in ANGLES:
        try:
            rows.append(quasi_static(knee, [a], 500.0))
        except KneedynError as exc:
            print(f"{name}: {exc}")
    t = pd.concat(rows, ignore_index=True)
    acl = [c for c in t.columns if c.startswith("F_ACL") or c == "F_AC"]
    pcl = [c for c in t.columns if c.startswith("F_PCL") or c == "F_PC"]
    t["F_ACL_total"] = t[acl].sum(axis=1)
    t["F_PCL_total"] = t[pcl].sum(axis=1)
    return t


def comparison_figure(tables: dict[str, pd.DataFrame]):
    with style() as plt:
        fig, axes = plt.subplots(2, 3, figsize=(13.0, 7.0), sharex=True)
        panels = [("PT_angle", 1.0, "patellar tendon angle [deg] (> 0 anterior)"),
                  ("PT_moment_arm", 1e3, "patellar tendon moment arm [mm]"),
                  ("PT_quad_ratio", 1.0, "F_PT / F_quadriceps [1]"),
                  ("F_ACL_total", 1.0, "ACL force, all bundles [N]"),
                  ("F_PCL_total", 1.0, "PCL force, all bundles [N]"),
                  ("N", 1.0, "tibiofemoral contact force [N]")]
        for ax, (col, scale, label) in zip(axes.flat, panels):
            for k, (name, t) in enumerate(tables.items()):
                ax.plot(t["flexion"], scale * t[col], "o-", ms=4, color=SERIES[k], label=name)
                if col == "N":
                    ax.plot(t["flexion"], t["N_pf"], "s--", ms=3, color=SERIES[k], label=f"{name}: patellofemoral")
            ax.set_ylabel(label)
        ax = axes[0, 0]
        ax.axhline(0.0, color="0.5", lw=0.8)
        z = IN_VIVO["pt_angle_zero_flexion_deg"]
        ax.axvline(z, color=SERIES[5], ls=":", label=f"in vivo (PMC1945121): > 0 below {z:g} deg, < 0 above")
        ax = axes[0, 1]
        lo, hi = IN_VIVO["pt_moment_arm_mm"]
        ax.axhspan(lo, hi, color=SERIES[5], alpha=0.12, label=f"in vivo (PMC2753825): {lo:g}-{hi:g} mm")
        ax = axes[0, 2]
        ax.axhline(1.0, color="0.5", lw=0.8)
        lim = IN_VIVO["ratio_above_one_max_flexion_deg"]
        ax.axvspan(0.0, lim, color=SERIES[5], alpha=0.12, label=f"in vivo (PMC4662057): > 1 at flexion <= {lim:g} deg")
        out = tables["lenhart2015-sagittal"].query("in_domain == 0")["flexion"]
        for k, ax in enumerate(axes.flat):
            if len(out):
                ax.axvspan(out.min() - 5.0, out.max() + 2.0, color="0.85", alpha=0.5, zorder=0,
                           label="lenhart2015: contacts beyond the sections (extrapolated)" if k == 0 else None)
            ax.legend(fontsize=7)
        for ax in axes[1]:
            ax.set_xlabel("flexion [deg]")
        fig.suptitle("quasi-static knees under 500 N of quadriceps force", x=0.01, ha="left")
        fig.tight_layout()
    return fig


def main() -> None:
    res = import_opensim(OSIM, tibiofemoral_contact="rigid", name="lenhart2015-sagittal",
                         path_lengths=read_path_lengths(OSIM.parent / "path-lengths.csv"))
    save(sections_figure(res), FIG / "lenhart2015-sections", formats=("png",))
    r = res.report
    print(f"{r['n_bodies']} bodies, {r['n_bundles']} bundles ({r['n_tibiofemoral']} femur-tibia, {r['n_patellar_tendon']} PT, "
          f"{len(r['dropped'])} not carried), {r['n_muscles']} muscles; quadriceps {r['quadriceps_max_isometric_force']:.1f} N")
    print("\n| group | bundles | 3-D, OpenSim [mm] mean (range) | 3-D, straight [mm] mean | projected [mm] mean (range) | "
          "reference strain (range) |")
    print("|---|---|---|---|---|---|")
    for g, d in r["groups"].items():
        l3, ls, l2 = (np.array(d[k]) for k in ("length_3d_mm", "length_straight_mm", "length_2d_mm"))
        print(f"| {g} | {d['n']} | {l3.mean():.1f} ({l3.min():.1f}-{l3.max():.1f}) | {ls.mean():.1f} | "
              f"{l2.mean():.1f} ({l2.min():.1f}-{l2.max():.1f}) | {min(d['strain_ref']):+.3f} to {max(d['strain_ref']):+.3f} |")
    print("\n| profile | points | degree | residual sd [mm] | domain [mm] |")
    print("|---|---|---|---|---|")
    for p, d in r["profiles"].items():
        print(f"| {p} | {d['n_points']} | {d['degree']} | {d['residual_sd_mm']:.3f} | {d['domain_mm'][0]:.1f} to {d['domain_mm'][1]:.1f} |")
    print("\nanterior drawer, lenhart2015-sagittal, quadriceps tone 200 N")
    print("| flexion [deg] | anterior force [N] | anterior translation [mm] | ACL before [N] | ACL with the push [N] | PCL with the push [N] |")
    print("|---|---|---|---|---|---|")
    knee = kneedyn.load_preset("lenhart2015-sagittal")
    for force in (89.0, 134.0):
        d = drawer(knee, [20.0, 30.0], force, quadriceps_N=200.0)
        for _, row in d.iterrows():
            print(f"| {row['flexion']:.0f} | {force:g} | {1e3 * row['anterior_translation']:.2f} | {row['F_ACL_base']:.0f} | "
                  f"{row['F_ACL']:.0f} | {row['F_PCL']:.0f} |")
    tables = {name: quasi_static_table(name) for name in ("lenhart2015-sagittal", "knee-with-patella")}
    save(comparison_figure(tables), FIG / "lenhart2015-quasi-static", formats=("png",))
    for name, t in tables.items():
        print(f"\n{name}, 500 N quadriceps")
        print("| flexion [deg] | PT angle [deg] | PT moment arm [mm] | F_PT/F_Q | ACL [N] | PCL [N] | N tibiofemoral [N] | N_pf [N] | M_hold [N m] | contacts on the domains |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for _, row in t.iterrows():
            print(f"| {row['flexion']:.0f} | {row['PT_angle']:.1f} | {1e3 * row['PT_moment_arm']:.1f} | {row['PT_quad_ratio']:.3f} | "
                  f"{row['F_ACL_total']:.0f} | {row['F_PCL_total']:.0f} | {row['N']:.0f} | {row['N_pf']:.0f} | {row['M_hold']:.1f} | "
                  f"{'yes' if row['in_domain'] else 'no: extrapolated'} |")


if __name__ == "__main__":
    main()

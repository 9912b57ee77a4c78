"""The table and figure of docs/model.md, "Rigid-unilateral contact": the paper's rect 60 N and
180 N 0.05 s cases under the bilateral rigid contact (the paper's), the rigid-unilateral one and
the compliant preset's, side by side.

    python examples/unilateral_study.py    # writes docs/figures/contact-laws.png, prints the table
"""

from __future__ import annotations

from pathlib import Path

import kneedyn
from kneedyn.plots.contact import contact_comparison_figure
from kneedyn.plots.style import save
from kneedyn.studies.contact_compare import contact_comparison

FIG = Path(__file__).resolve().parents[1] / "docs" / "figures"
MODELS = ["moeinzadeh1983", "moeinzadeh1983-unilateral", "moeinzadeh1983-compliant"]


def main() -> None:
    loads = [(f"rect {a:g} N 0.05 s", kneedyn.RectangularPulse(a, 0.05)) for a in (60.0, 180.0)]
    table, results = contact_comparison([kneedyn.load_preset(m) for m in MODELS], loads)
    print("| case | contact | stop | turning point [s, deg] | peak N [N] | least N [N] | peak F_AC [N] | lift-offs | "
          "longest apart [ms] | widest gap [mm] | impacts |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for _, r in table.iterrows():
        turn = "–" if r["turning_time_s"] != r["turning_time_s"] else f"{r['turning_time_s']:.4f}, {r['turning_flexion_deg']:.2f}"
        print(f"| {r['load']} | {r['contact']} | {r['status'].lower().replace('_', ' ')} | {turn} | {r['peak_N_N']:.0f} | "
              f"{r['min_N_N']:.1f} | {r['peak_F_AC_N']:.0f} | {r['lift_offs']} | {r['longest_apart_ms']:.1f} | "
              f"{r['widest_gap_mm']:.3f} | {r['impacts'] if r['contact'].startswith('rigid') else '–'} |")
    save(contact_comparison_figure(results, [name for name, _ in loads]), FIG / "contact-laws", formats=("png",))


if __name__ == "__main__":
    main()

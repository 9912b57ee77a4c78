"""Every output array of thirteen runs and a batch, saved, or compared bit for bit with a saved set.

A refactor of the compiled code that changes no arithmetic must leave every figure the same, to
the last bit (the regression fixtures only bound the paper preset's to 1e-7 of their peaks). Save
the arrays with the commit before the change, then compare them with the change:

    PYTHONPATH=<old checkout>/src python benchmarks/bitwise.py save before.npz
    python benchmarks/bitwise.py save after.npz
    python benchmarks/bitwise.py compare before.npz after.npz     # exit code 1 if any differs

The runs: the paper preset under rect 60 N (on the grid), exp-sine 60 N and an off-grid rect
pulse (the pieces at load jumps); the compliant, rigid-unilateral (contact events),
Blankevoort and patella presets; generalized-alpha with and without events; the adaptive
stepper on four of them; and a batch of three paper runs. Each to 0.3 s. Uses only kneedyn's
public API, so the commit before can be any since the adaptive stepper and the batch.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

FIELDS = ("Z", "V", "LF", "LL", "LR", "IT", "LD", "WE", "events", "T")
ADAPTIVE = {"adaptive": True, "stop_at_turning_point": True}


def cases():
    import kneedyn

    rect, expsine = kneedyn.RectangularPulse, kneedyn.ExpSinePulse
    return [
        ("rect60", "moeinzadeh1983", rect(60.0, 0.05), {}),
        ("expsine60", "moeinzadeh1983", expsine(60.0, 0.15), {}),
        ("offgrid", "moeinzadeh1983", rect(60.0, 0.05123), {}),
        ("compliant", "moeinzadeh1983-compliant", rect(180.0, 0.05), {}),
        ("unilateral", "moeinzadeh1983-unilateral", rect(180.0, 0.05), {"unilateral": True}),
        ("blankevoort", "moeinzadeh1983-blankevoort", rect(60.0, 0.05), {}),
        ("patella", "knee-with-patella", None, {}),
        ("ga", "moeinzadeh1983", rect(60.0, 0.05), {"integrator": "generalized-alpha"}),
        ("ga_unilateral", "moeinzadeh1983-unilateral", rect(180.0, 0.05), {"unilateral": True, "integrator": "generalized-alpha"}),
        ("adaptive_rect60", "moeinzadeh1983", rect(60.0, 0.05), ADAPTIVE),
        ("adaptive_offgrid", "moeinzadeh1983", rect(60.0, 0.05123), ADAPTIVE),
        ("adaptive_compliant", "moeinzadeh1983-compliant", rect(180.0, 0.05), ADAPTIVE),
        ("adaptive_unilateral", "moeinzadeh1983-unilateral", rect(180.0, 0.05), {"adaptive": True, "unilateral": True}),
    ]


def save(path: str) -> None:
    import kneedyn
    from kneedyn.simulate import SolverSettings, integrate, integrate_batch, model_elements, prepare

    out: dict[str, np.ndarray] = {}
    for name, preset, load, options in cases():
        raw = integrate(kneedyn.load_preset(preset), load, settings=SolverSettings(t_end=0.3, **options))
        for field in FIELDS:
            if getattr(raw, field, None) is not None:
                out[f"{name}/{field}"] = np.asarray(getattr(raw, field))
        out[f"{name}/status"] = np.array([int(raw.status), raw.rows, raw.turn_row])
        print(f"{name}: status {int(raw.status)}, {raw.rows} rows, {int(np.sum(raw.IT))} Newton iterations")
    settings = SolverSettings(t_end=0.3)
    paper = kneedyn.load_preset("moeinzadeh1983")
    runs = [prepare(model_elements(paper, kneedyn.RectangularPulse(a, 0.05)), settings) for a in (40.0, 60.0, 80.0)]
    out["batch"] = integrate_batch(runs, settings)
    np.savez(path, **out)


def compare(path_a: str, path_b: str) -> int:
    a, b = np.load(path_a), np.load(path_b)
    differ = 0
    for key in sorted(set(a.files) | set(b.files)):
        if key not in a.files or key not in b.files:
            print(f"{key}: only in {path_a if key in a.files else path_b}")
            differ += 1
        elif a[key].shape != b[key].shape or not np.array_equal(a[key], b[key], equal_nan=True):
            delta = np.nanmax(np.abs(a[key] - b[key])) if a[key].shape == b[key].shape else "shapes differ"
            print(f"{key}: differs ({delta})")
            differ += 1
    print(f"{len(a.files)} arrays, {differ} differ")
    return 1 if differ else 0


def main() -> None:
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("save").add_argument("path")
    c = sub.add_parser("compare")
    c.add_argument("before")
    c.add_argument("after")
    args = ap.parse_args()
    if args.command == "save":
        save(args.path)
    else:
        sys.exit(compare(args.before, args.after))


if __name__ == "__main__":
    main()

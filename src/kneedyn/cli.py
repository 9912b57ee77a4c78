"""The ``kneedyn`` command."""

from __future__ import annotations

import functools
import gc
import os
import sys
import time
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from .errors import InputError, KneedynError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False, rich_markup_mode=None,
                  help="Dynamic simulation of the human knee (Moeinzadeh, Engin & Akkas 1983).")
# Wide tables stay readable when piped to a file or a CI log (Rich assumes 80 columns there).
out = Console(width=None if sys.stdout.isatty() else 160)
err = Console(stderr=True, width=None if sys.stderr.isatty() else 160)


def _print_version(value: bool) -> None:
    if value:
        from ._version import __version__

        print(f"kneedyn {__version__}")
        raise typer.Exit()


def _terminate(signum, frame) -> None:
    """SIGTERM ends the command as Ctrl-C does: the writes under way remove their temporary files."""
    raise SystemExit(128 + signum)


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_print_version, is_eager=True, help="Print the version.")] = False,
    debug: Annotated[bool, typer.Option("--debug", help="Show the traceback of an unexpected error.")] = False,
) -> None:
    """kneedyn: dynamic simulation of the human knee."""
    import signal
    import threading

    os.environ.setdefault("KNEEDYN_COMPILE_NOTICE", "1")  # a first compile is announced (kneedyn._notice.compile_notice)
    if debug:
        os.environ["KNEEDYN_DEBUG"] = "1"
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)


#: the CLI's pulse shapes: the keys of the load-shape registry (``none``: no force)
PulseShape = Enum("PulseShape", {k.upper(): k for k in ("rect", "expsine", "table", "none")}, type=str)
Outside = Enum("Outside", {k.upper(): k for k in ("zero", "hold")}, type=str)
#: the quadriceps' pulse shapes (a tabulated quadriceps goes in a --loads file)
QuadPulse = Enum("QuadPulse", {k.upper(): k for k in ("rect", "expsine")}, type=str)


def fail(message: str, code: int = 2) -> None:
    err.print(f"[bold red]error:[/] {escape(message)}", highlight=False)
    raise typer.Exit(code)


def input_errors(command):
    """Bad input anywhere in a command: one sentence naming the field, exit code 2."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except KneedynError as exc:
            fail(str(exc))
        except OSError as exc:  # a directory that cannot be made, a file that cannot be read
            where = exc.filename if exc.filename is not None else "a file"
            fail(f"{where}: {exc.strerror or exc}.")
        except MemoryError:
            fail("the computation needs more memory than this machine has; ask for fewer rows, runs or frames.")
        except (typer.Exit, typer.Abort, KeyboardInterrupt, SystemExit):
            raise
        except Exception as exc:  # the net under the checks: one sentence, exit 3
            if os.environ.get("KNEEDYN_DEBUG"):
                raise
            fail(f"unexpected {type(exc).__name__}: {exc}. This is a bug in kneedyn; please report it with the command "
                 "line (rerun with kneedyn --debug ... to see the traceback).", code=3)

    return wrapper


def _geometry(knee) -> dict:
    """A model's description without its loads (a result's metadata keeps the loads' histories
    apart, and the export needs bodies, profiles and ligaments only)."""
    d = knee.to_dict()
    d.pop("loads", None)
    return d


def check_out_dir(path: Path) -> None:
    """Refuse an output directory that is a file."""
    if path.exists() and not path.is_dir():
        raise KneedynError(f"--out: {path} is a file; the output is a directory (give a new or an existing directory).")


def check_out_not_input(out_file: Optional[Path], *inputs: Optional[Path]) -> None:
    """Refuse an output (or its JSON sidecar) that is one of the command's input files."""
    if out_file is None:
        return
    targets = [out_file, out_file.with_suffix(".json")] if out_file.suffix.lower() == ".csv" else [out_file]
    for src in inputs:
        if src is None or not src.exists():
            continue
        for t in targets:
            if t.exists() and os.path.samefile(t, src):
                raise KneedynError(f"--out: {out_file} would overwrite the input file {src}; choose another output name.")


def resolve_model(preset: Optional[str], model_file: Optional[Path]):
    from .presets import load_model, load_preset

    if preset and model_file:
        raise KneedynError("--preset and --model exclude each other; give one.")
    if preset is not None and not preset.strip():
        raise KneedynError("--preset: the preset name is empty.")
    return load_model(model_file) if model_file else load_preset(preset or "moeinzadeh1983")


FIGURE_SUFFIXES = (".png", ".svg", ".pdf")


def check_figure_path(path: Optional[Path], option: str, noun: str = "figure") -> None:
    """Refuse a figure file that is not .png, .svg or .pdf, before any work is done."""
    if path is not None and path.suffix.lower() not in FIGURE_SUFFIXES:
        raise KneedynError(f"{option}: the {noun} must end in .png, .svg or .pdf, got {path.name!r}.")


def save_figure(fig, path: Path) -> None:
    """Write ``fig`` to ``path`` in the format its suffix names (atomically) and say so."""
    from .plots.style import save

    save(fig, path.with_suffix(""), formats=(path.suffix.lstrip(".").lower(),))
    out.print(f"wrote {path}")


def make_load(shape: PulseShape, amplitude: float, duration: float, pulse_file: Optional[Path], outside: str = "zero",
              prefix: str = "--"):
    """The load history the options describe; a bad value is reported under its option (``prefix``
    + amplitude or duration)."""
    from .model.loads import LoadShape, TabulatedLoad, pulse

    if shape.value == LoadShape.TABLE.key:
        if pulse_file is None:
            raise InputError("--pulse-file", "--pulse table needs --pulse-file with (time, value) rows.")
        return TabulatedLoad.from_csv(pulse_file, outside=outside)
    if pulse_file is not None:
        raise InputError("--pulse-file", f"a pulse file is read only with --pulse table (not --pulse {shape.value}).")
    try:
        return pulse(shape.value, amplitude, duration)
    except InputError as exc:
        raise InputError(f"{prefix}{exc.field.split('.')[-1]}", str(exc).split(": ", 1)[1]) from None


def _expsine_peak(load: dict) -> float:
    """The largest value of the exp-sine shape per unit amplitude, for the load's decay c."""
    import numpy as np

    u = np.linspace(0.0, 1.0, 20001)
    return float((np.exp(-load.get("decay", 4.73) * u * u) * np.sin(np.pi * u)).max())


def _options_in_effect(pulse, amplitude, duration, moment_amplitude, moment_duration, quadriceps_amplitude,
                       quadriceps_duration, quadriceps_pulse) -> None:
    """Refuse an option that would do nothing (given without the option it qualifies)."""
    if pulse.value == "none" and (amplitude is not None or duration is not None):
        raise KneedynError("--pulse none applies no force, so --amplitude and --duration do nothing: drop them or choose a "
                           "pulse shape.")
    if pulse.value == "table" and (amplitude is not None or duration is not None):
        raise KneedynError("--pulse table takes its times and values from --pulse-file, so --amplitude and --duration do "
                           "nothing: drop them.")
    if moment_duration is not None and moment_amplitude == 0.0:
        raise KneedynError("--moment-duration applies to a moment: give --moment-amplitude too, or leave it out.")
    for name, value in (("--quadriceps-duration", quadriceps_duration), ("--quadriceps-pulse", quadriceps_pulse)):
        if value is not None and quadriceps_amplitude is None:
            raise KneedynError(f"{name} applies to the quadriceps: give --quadriceps-amplitude too, or leave {name} out.")


def summary_table(result) -> Table:
    s = result.summary()
    loads = result.metadata["loads"]
    drive = loads["force"].get("shape")
    if drive == "none" and "F_quad" in loads:
        q = loads["F_quad"]
        drive = f"quadriceps {q.get('shape')}" + (f" {q['amplitude']:g} N {q['duration']:g} s" if "amplitude" in q else "")
    tab = Table(title=f"kneedyn run: {result.metadata['model']['name']}, {drive}")
    tab.add_column("quantity")
    tab.add_column("value", justify="right")
    tab.add_column(escape("at t [s]"), justify="right")
    for name in result.ligament_names:
        tab.add_row(escape(f"peak F_{name} [N]"), f"{s[f'peak_F_{name}']:.1f}", f"{s[f't_peak_F_{name}']:.4f}")
    tab.add_row(escape("peak contact force N [N]"), f"{s['peak_N']:.1f}", f"{s['t_peak_N']:.4f}")
    have, col = set(result.column_names), result.column
    time_s = col("time")
    for name, label in (("F_quad", "peak quadriceps force [N]"), ("F_PT", "peak patellar tendon force [N]"),
                        ("N_pf", "peak patellofemoral force [N]")):
        if name in have:
            k = int(col(name).argmax())
            tab.add_row(escape(label), f"{col(name)[k]:.1f}", f"{time_s[k]:.4f}")
    tab.add_row(escape("flexion at start [deg]"), f"{col('flexion')[0]:.2f}", "0")
    tab.add_row(escape("flexion at end [deg]"), f"{s['end_flexion']:.2f}", f"{s['end_time']:.4f}")
    tp = result.metadata.get("turning_point")
    if tp:
        tab.add_row(escape("turning point flexion [deg]"), f"{tp['flexion']:.2f}", f"{tp['time']:.4f}")
    if "gap" in have:  # a contact that can part
        gap = col("gap")
        law = result.metadata["model"].get("contact", {}).get("law", "")
        if law != "rigid-unilateral":  # a rigid contact does not penetrate
            k = int(gap.argmin())
            tab.add_row(escape("largest penetration [mm]"), f"{-1e3 * gap[k]:.3f}", f"{time_s[k]:.4f}")
        apart = gap > 1e-9
        tab.add_row(escape("share of the run apart [%]"), f"{100 * apart.mean():.1f}", "")
        if apart.any():
            tab.add_row(escape("first lift-off"), "", f"{time_s[apart][0]:.4f}")
    ct = result.metadata["contact_tension"]
    if ct["occurred"]:
        tab.add_row("[yellow]" + escape("contact tension: most negative N [N]") + "[/]", f"{ct['min_N']:.2f}",
                    f"{ct['first_time_s']:.4f}-{ct['last_time_s']:.4f}")
    tab.add_row("stopped because", result.metadata["status"].lower().replace("_", " "), f"{s['end_time']:.4f}")
    return tab


@app.command()
@input_errors
def run(
    preset: Annotated[Optional[str], typer.Option(help="Preset name (default moeinzadeh1983).")] = None,
    model: Annotated[Optional[Path], typer.Option("--model", help="A model TOML file in the preset format.")] = None,
    pulse: Annotated[PulseShape, typer.Option(help="Force pulse shape.")] = PulseShape.RECT,
    amplitude: Annotated[Optional[float], typer.Option(help="Pulse amplitude A [N] of the external force; positive extends "
                                                      "(default 60 N, or none when the quadriceps drives the run).")] = None,
    duration: Annotated[Optional[float], typer.Option(help="Pulse duration t0 [s] (default 0.05 s).")] = None,
    pulse_file: Annotated[Optional[Path], typer.Option(help="CSV of (time [s], force [N]) for --pulse table; linear between rows.")] = None,
    pulse_outside: Annotated[Optional[Outside], typer.Option(help="The --pulse-file force before its first and after its last row: zero (a pulse; "
                                                        "a non-zero end value is a jump) or hold (the end values hold).")] = None,
    moment_amplitude: Annotated[float, typer.Option(help="Moment amplitude [N m], same shape as the force; positive extends.")] = 0.0,
    moment_duration: Annotated[Optional[float], typer.Option(help="Moment duration [s] (default: the force's --duration).")] = None,
    loads_file: Annotated[Optional[Path], typer.Option("--loads", help="TOML file of [[loads]] (force, moment, line) added to the run.")] = None,
    quadriceps_amplitude: Annotated[Optional[float], typer.Option(help="Quadriceps force amplitude [N] (a model with a patella, "
                                                                "e.g. --preset knee-with-patella).")] = None,
    quadriceps_duration: Annotated[Optional[float], typer.Option(help="Quadriceps pulse duration [s] (default 0.1 s).")] = None,
    quadriceps_pulse: Annotated[Optional[QuadPulse], typer.Option(help="Quadriceps pulse shape (default expsine: A exp(-c (t/t0)^2) "
                                                                 "sin(pi t/t0), whose peak is below A; rect: A for t0).")] = None,
    t_end: Annotated[float, typer.Option(help="End time [s].")] = 0.6,
    dt: Annotated[Optional[float], typer.Option(help="Time step [s] (default: the model's, else the paper's 1e-4 s).")] = None,
    stop_flexion: Annotated[float, typer.Option(help="Stop when flexion reaches this [deg] (-6: 6 deg hyperextension).")] = -6.0,
    stop_at_turning: Annotated[bool, typer.Option(help="Stop at the turning point of the extension.")] = False,
    unilateral: Annotated[bool, typer.Option(help="Stop with an error if the contact would have to pull.")] = False,
    out_file: Annotated[Optional[Path], typer.Option("--out", help="Write the full series (.csv, .parquet, or .mot for OpenSim).")] = None,
    plot: Annotated[Optional[Path], typer.Option(help="Draw flexion, forces and contact points (.png, .svg or .pdf).")] = None,
    adaptive: Annotated[bool, typer.Option(help="Error-controlled steps (the same Newmark step, its length chosen); "
                                           "--dt is then the first step.")] = False,
    tol: Annotated[Optional[float], typer.Option(help="With --adaptive: the local error per step [m and rad] (default "
                                                 "2e-8: the paper's cases within 0.01 deg and 0.5 % of the reference).")] = None,
    output_dt: Annotated[Optional[float], typer.Option(help="With --adaptive: rows on this uniform grid [s] instead of at "
                                                       "the accepted steps.")] = None,
    max_step: Annotated[Optional[float], typer.Option(help="With --adaptive: the longest step [s].")] = None,
    integrator: Annotated[Optional[str], typer.Option(help="The time integrator: newmark (the paper's rule) or "
                                                      "generalized-alpha (numerically damped contact forces); default: "
                                                      "the model's, else newmark.")] = None,
    rho_inf: Annotated[Optional[float], typer.Option(help="With --integrator generalized-alpha: the spectral radius at "
                                                     "infinite frequency, 0 to 1 (default 0.9; 1: no damping).")] = None,
) -> None:
    """Simulate one load case and print a summary."""
    from .model.loads import LoadShape
    from .simulate import simulate
    from .solve.result import SimulationFailed

    knee = resolve_model(preset, model)
    _options_in_effect(pulse, amplitude, duration, moment_amplitude, moment_duration, quadriceps_amplitude,
                       quadriceps_duration, quadriceps_pulse)
    check_out_not_input(out_file, pulse_file, loads_file, model)
    duration = 0.05 if duration is None else duration
    if pulse_outside is not None and pulse.value != LoadShape.TABLE.key:
        raise KneedynError("--pulse-outside: only a --pulse table load has an outside; drop it or use --pulse table.")
    if amplitude is None and quadriceps_amplitude is not None and pulse.value != LoadShape.TABLE.key:
        force = None  # the quadriceps drives the run
    else:
        force = make_load(pulse, 60.0 if amplitude is None else amplitude, duration, pulse_file,
                          pulse_outside.value if pulse_outside else "zero")
    moment = None
    if moment_amplitude != 0.0:
        if pulse.value not in ("rect", "expsine"):
            raise KneedynError("--moment-amplitude: the moment takes the force's pulse shape, so --pulse must be rect or expsine.")
        moment = make_load(pulse, moment_amplitude, moment_duration if moment_duration is not None else duration, None,
                           prefix="--moment-")
    extra = []
    if loads_file is not None:
        from .presets import load_loads

        extra = load_loads(loads_file)
    if quadriceps_amplitude is not None:
        history = make_load(PulseShape((quadriceps_pulse or QuadPulse.EXPSINE).value), quadriceps_amplitude,
                            0.1 if quadriceps_duration is None else quadriceps_duration, None, prefix="--quadriceps-")
        try:
            extra = [*extra, knee.quadriceps(history)]
        except InputError as exc:
            field = "--quadriceps-amplitude" if exc.field == "quadriceps" else exc.field
            raise InputError(field, str(exc).split(": ", 1)[1]) from None
    check_figure_path(plot, "--plot")
    if out_file is not None and out_file.suffix.lower() not in (".csv", ".parquet", ".pq", ".mot"):
        raise KneedynError(f"--out: the output file must end in .csv, .parquet or .mot (OpenSim), got {out_file.name!r}.")
    if not adaptive:
        for name, value in (("--tol", tol), ("--output-dt", output_dt), ("--max-step", max_step)):
            if value is not None:
                raise KneedynError(f"{name} applies to error-controlled steps only: add --adaptive, or leave {name} out.")
    stepping = {"adaptive": True, "output_dt": output_dt, "max_step": max_step,
                **({"tol": tol} if tol is not None else {})} if adaptive else {}
    try:
        result = simulate(knee, force=force, moment=moment, loads=extra, t_end=t_end, dt=dt, stop_flexion_deg=stop_flexion,
                          stop_at_turning_point=stop_at_turning, unilateral=unilateral, integrator=integrator,
                          rho_inf=rho_inf, **stepping)
        failed = None
    except SimulationFailed as exc:
        result, failed = exc.result, exc
    out.print(summary_table(result))
    if out_file is not None:
        result.save(out_file)
        out.print(f"wrote {result.rows} rows to {out_file}")
    if plot is not None:
        from .plots.run import run_figure

        save_figure(run_figure(result), plot)
    if result.metadata["contact_tension"]["occurred"] and result.metadata["contact_tension"].get("bilateral", True):
        ct = result.metadata["contact_tension"]
        out.print(f"[yellow]note:[/] the bilateral contact carried tension (N < 0) for {ct['steps']} steps "
                  f"between t = {ct['first_time_s']:.4f} and {ct['last_time_s']:.4f} s, most negative N = {ct['min_N']:.3g} N; "
                  "use --unilateral to make this an error, or a rigid-unilateral contact (--preset "
                  "moeinzadeh1983-unilateral) to let the tibia lift off there.", highlight=False)
    import numpy as np

    if "gap" in result.column_names and "separations" not in result.metadata:  # a compliant contact: its spells apart
        apart = result.column("gap") > 1e-9
        spells = int(np.count_nonzero(apart[1:] & ~apart[:-1]) + apart[0])
        if spells:
            out.print(f"the contact parted {spells} time(s), apart for {100 * apart.mean():.1f} % of the run (first at "
                      f"t = {result.column('time')[apart][0]:.4f} s); the gap column holds the separation [m].",
                      highlight=False)
    drives = [ld for ld in result.metadata["loads"].values() if ld.get("shape") == "expsine" and "amplitude" in ld]
    if drives:
        out.print(f"note: an exp-sine pulse A exp(-c (t/t0)^2) sin(pi t/t0) peaks at {_expsine_peak(drives[0]):.3f} A "
                  f"(c = {drives[0].get('decay', 4.73):g}), below its amplitude A.", highlight=False)
    for name, sep in result.metadata.get("separations", {}).items():
        out.print(f"{name}: {sep['lift_offs']} lift-off(s), {sep['impacts']} impact(s), longest spell apart "
                  f"{1e3 * sep['longest_apart_s']:.1f} ms{' (apart at the end)' if sep['apart_at_end'] else ''}, "
                  f"{sep['dissipated_J']:.3g} J dissipated; each event is in the result's metadata (contact_events).",
                  highlight=False)
    if adaptive:
        st = result.metadata["solver"]["adaptive"]["steps"]
        out.print(f"adaptive steps: {st['accepted']} accepted, {st['rejected']} rejected, from "
                  f"{st['smallest_step_s']:.3g} to {st['largest_step_s']:.3g} s", highlight=False)
    for w in result.metadata.get("warnings", []):
        err.print(f"[yellow]warning:[/] {escape(w)}", highlight=False)
    if failed is not None:
        fail(result.message, code=1)
    if result.status.at_model_limit:
        out.print(f"[yellow]note:[/] {escape(result.message)}", highlight=False)
    else:
        out.print(result.message)


@app.command()
@input_errors
def verify(
    preset: Annotated[Optional[str], typer.Option(help="Preset name (default moeinzadeh1983).")] = None,
    model: Annotated[Optional[Path], typer.Option("--model", help="A model TOML file in the preset format.")] = None,
    quick: Annotated[bool, typer.Option(help="Two cases instead of eight.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
    integrator: Annotated[Optional[str], typer.Option(help="newmark or generalized-alpha (its contact forces are then "
                                                      "compared raw); default: the model's, else newmark.")] = None,
    rho_inf: Annotated[Optional[float], typer.Option(help="With --integrator generalized-alpha: the spectral radius at "
                                                     "infinite frequency, 0 to 1 (default 0.9).")] = None,
) -> None:
    """Check Newmark against the independent reference: agreement, order 2, energy balance."""
    import json

    from .simulate import SolverSettings
    from .studies.verify import Tolerances, run_verify

    knee = resolve_model(preset, model)
    tol = Tolerances()
    solver = {k: v for k, v in (("integrator", integrator), ("rho_inf", rho_inf)) if v is not None}
    if solver:
        SolverSettings(**solver)  # bad settings: one sentence before any case runs
    if as_json:
        report = run_verify(knee, quick=quick, tol=tol, solver=solver)
        print(json.dumps(report, indent=2))
    else:
        with out.status("verifying ..."):
            report = run_verify(knee, quick=quick, tol=tol, solver=solver)
        out.print(verify_table(report))
        out.print(escape(
            f"tolerances: |d flexion| <= {tol.flexion_deg} deg; |dN|, |dF_lig| <= {report['force_rel_used']:.1%} of the peak; "
            f"order in [{tol.order_min}, {tol.order_max}]; energy error <= {tol.energy_rel:g} of the external work"))
        for row in report["cases"]:
            if row.get("error"):  # a case that could not be compared says why
                out.print(f"[red]{escape(row['case'])}:[/] {escape(row['error'])}", highlight=False)
        out.print("[bold green]all checks passed[/]" if report["passed"] else "[bold red]some checks failed[/]")
    if not report["passed"]:
        raise typer.Exit(1)


@app.command()
@input_errors
def paper(
    out_dir: Annotated[Path, typer.Option("--out", help="Directory for figures and reports.")] = Path("paper-out"),
    preset: Annotated[Optional[str], typer.Option(help="Preset name (default moeinzadeh1983).")] = None,
    model: Annotated[Optional[Path], typer.Option("--model", help="A model TOML file in the preset format.")] = None,
) -> None:
    """Reproduce the paper: every load case of Figs. 3-7, the figures and a report."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from .studies.paper import paper_cases
    from .studies.report import write_paper

    check_out_dir(out_dir)
    knee = resolve_model(preset, model)
    from .plots.paper_figures import FIGURES

    total = len(paper_cases()) + len(FIGURES)
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), console=out) as bar:
        task = bar.add_task("paper cases", total=total)
        res = write_paper(knee, out_dir, progress=lambda what: bar.update(task, advance=1, description=f"done {what}"))
    rows = res["statements"]
    tab = Table(title="Statements of Moeinzadeh et al. (1983)")
    tab.add_column("verdict")
    tab.add_column("statement")
    for r in rows:
        color = {True: "green", False: "red", None: "white"}[r.verdict]
        tab.add_row(f"[{color}]{r.verdict_text}[/]", escape(r.claim))
    out.print(tab)
    from .studies.paper import tally

    out.print(f"{tally(rows)}; "
              f"figures and report.md / report.html in {out_dir}")


@app.command("fit-profile")
@input_errors
def fit_profile_cmd(
    points: Annotated[Path, typer.Argument(help="CSV of digitized (x, y) points.")],
    confidence: Annotated[float, typer.Option(help="Confidence level of the F tests.")] = 0.95,
    max_degree: Annotated[int, typer.Option(help="Largest degree considered.")] = 8,
    unit: Annotated[str, typer.Option(help="Unit of the points: m, cm or mm.")] = "m",
    as_json: Annotated[bool, typer.Option("--json", help="Print the fit as JSON.")] = False,
    plot: Annotated[Optional[Path], typer.Option(help="Draw points, fit and residuals to this file.")] = None,
) -> None:
    """Fit the lowest-degree polynomial that adequately represents digitized profile points."""
    import json

    from .fit import fit_profile, plot_fit, read_points

    x, y = read_points(points, unit)
    fit = fit_profile(x, y, confidence=confidence, max_degree=max_degree, where=str(points))
    if plot is not None:
        plot_fit(fit, x, y, plot)
    if as_json:
        print(json.dumps(fit.to_dict(), indent=2))
        return
    tab = Table(title=f"Polynomial degree selection: {fit.n_points} points, {fit.confidence:.0%} confidence")
    for col in ("degree", "residual sd [mm]", "vs next: F", "df", "p", "next significantly better?"):
        tab.add_column(escape(col), justify="right")
    by_deg = {c.degree: c for c in fit.comparisons}
    for n in sorted(fit.residual_sd):
        c = by_deg.get(n)
        mark = "  <- chosen" if n == fit.degree else ""
        tab.add_row(f"{n}{mark}", f"{fit.residual_sd[n] * 1e3:.4f}",
                    f"{c.f_statistic:.4g}" if c else "", f"1, {c.df_den}" if c else "",
                    f"{c.p_value:.3g}" if c else "", ("yes" if c.significant else "no") if c else "")
    out.print(tab)
    terms = " ".join(f"{'+' if v >= 0 else '-'} {abs(v):.7g}" + (f" x^{k}" if k > 1 else " x" if k == 1 else "")
                     for k, v in enumerate(fit.coefficients))
    out.print(escape(f"y = {terms.lstrip('+ ')}   [x, y in m]"))
    out.print(escape(f"coefficients (ascending, for a model file): {list(fit.coefficients)}"))
    for note in fit.notes:
        out.print(f"[yellow]note:[/] {escape(note)}")
    if plot is not None:
        out.print(f"wrote {plot}")


@app.command()
@input_errors
def sweep(
    study_file: Annotated[Path, typer.Argument(help="Study TOML (parameters, design, outputs).")],
    workers: Annotated[Optional[int], typer.Option(help="Local workers: threads of one Dask worker (default: all cores).")] = None,
    processes: Annotated[bool, typer.Option(help="Local workers as separate processes instead of threads.")] = False,
    scheduler: Annotated[Optional[str], typer.Option(help="An existing Dask scheduler, tcp://host:port.")] = None,
    out_dir: Annotated[Optional[Path], typer.Option("--out", help="Result directory (default: sweep-<name>).")] = None,
    resume: Annotated[bool, typer.Option(help="Continue a stopped sweep; computes only the missing runs.")] = False,
) -> None:
    """Run a parameter sweep or a sampling design on Dask; rows stream into a Parquet dataset."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from .studies.study import Study
    from .studies.sweep import run_sweep

    if scheduler is not None:
        import re

        if not re.fullmatch(r"(tcp|tls|inproc|ws|wss)://[^\s:/]+:\d{1,5}", scheduler):
            raise KneedynError(f"--scheduler: {scheduler!r} is not a Dask scheduler address; give tcp://host:port.")
    study = Study.from_file(study_file)
    target = out_dir or Path(f"sweep-{study.spec.study.name}")
    check_out_dir(target)
    started = time.perf_counter()

    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("failed {task.fields[failed]}"), TextColumn("{task.fields[rate]}"),
                  TimeElapsedColumn(), console=out) as bar:
        task = bar.add_task(study.spec.study.name, total=study.n_runs, failed=0, rate="")
        first_done: list[int] = []

        def update(done: int, failed: int, total: int) -> None:
            if not first_done:
                first_done.append(done)
            elapsed = time.perf_counter() - started
            rate = f"{(done - first_done[0]) / elapsed:.0f} runs/s" if done > first_done[0] else ""
            bar.update(task, completed=done, failed=failed, rate=rate)

        try:
            stats = run_sweep(study, target, workers=workers, scheduler=scheduler, resume=resume, progress=update,
                              processes=processes)
        except KeyboardInterrupt:
            bar.stop()
            fail(f"interrupted; the chunks finished so far are kept in {target}/runs: continue with --resume.", code=130)
    out.print(f"{stats.computed_runs} runs computed, {stats.skipped_runs} already done, {stats.failed_runs} failed; "
              f"{stats.rate:.1f} runs/s; results in {target}/runs")


#: the most frames of one animation (each is drawn and held by the GIF writer)
MAX_FRAMES = 20_000

#: the most values a list option expands to (each is a run or an equilibrium to solve)
MAX_VALUES = 10_000


def _numbers(text: str, option: str, positive: bool = False) -> list[float]:
    """``a,b,c`` or ``start:stop:step`` (stop included) as numbers: at least one, each finite
    (and > 0 with ``positive``), at most :data:`MAX_VALUES` of them."""
    import math

    import numpy as np

    try:
        if ":" in text:
            a, b, c = (float(v) for v in text.split(":"))
            if not all(math.isfinite(v) for v in (a, b, c, (b - a) / c if c else 0.0)) or c == 0.0 or (b - a) / c < 0:
                raise ValueError
            if (b - a) / c + 1 > MAX_VALUES:
                raise KneedynError(f"{option}: {text!r} expands to {int((b - a) / c) + 1:,} values; at most "
                                   f"{MAX_VALUES:,} are solved in one command.")
            values = [float(v) for v in np.round(np.arange(a, b + 0.5 * c, c), 12)]
        else:
            values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise KneedynError(f"{option}: expected numbers as a,b,c or start:stop:step, got {text!r}.") from None
    if not values:
        raise KneedynError(f"{option}: expected at least one number, got {text!r}.")
    if len(values) > MAX_VALUES:
        raise KneedynError(f"{option}: {len(values):,} values; at most {MAX_VALUES:,} are solved in one command.")
    if not all(math.isfinite(v) for v in values):
        raise KneedynError(f"{option}: every value must be a finite number, got {text!r}.")
    if positive and min(values) <= 0.0:
        raise KneedynError(f"{option}: every value must be > 0, got {min(values):g}.")
    return values


def _study_outputs(table, out_path: Path, plot: Optional[Path], figure, meta: dict, units: dict) -> None:
    from .solve.result import write_csv

    if out_path.suffix.lower() != ".csv":
        raise KneedynError(f"--out: the table is written as .csv, got {out_path.name!r}.")
    check_figure_path(plot, "--plot")
    write_csv(table, out_path, {**meta, "units": units})
    out.print(f"wrote {len(table)} rows to {out_path}")
    if plot is not None:
        save_figure(figure(), plot)


@app.command("quasi-static")
@input_errors
def quasi_static_cmd(
    preset: Annotated[Optional[str], typer.Option(help="Preset name (default knee-with-patella).")] = None,
    model: Annotated[Optional[Path], typer.Option("--model", help="A model TOML file with a [patella].")] = None,
    quadriceps: Annotated[float, typer.Option(help="Steady quadriceps force [N].")] = 500.0,
    flexion: Annotated[str, typer.Option(help="Flexion angles [deg]: a,b,c or start:stop:step, solved in this order.")] = "55:0:-5",
    out_file: Annotated[Path, typer.Option("--out", help="Table of the equilibria (.csv).")] = Path("quasi-static.csv"),
    plot: Annotated[Optional[Path], typer.Option(help="Figure against the in vivo data (.png, .svg or .pdf).")] = None,
) -> None:
    """The knee held at a series of flexion angles under a steady quadriceps force: patellar tendon
    angle and moment arm, tendon-to-quadriceps force ratio, effective quadriceps moment arm."""
    from ._version import __version__
    from .model.loads import ZeroLoad
    from .solve.result import column_units
    from .studies.patella import QUASI_STATIC_UNITS, quasi_static

    knee = resolve_model(preset or (None if model else "knee-with-patella"), model)
    angles = _numbers(flexion, "--flexion")
    with out.status("solving the equilibria ..."):
        table = quasi_static(knee, angles, quadriceps)
    units = {**column_units(knee.elements((knee.quadriceps(ZeroLoad()),))), **QUASI_STATIC_UNITS}
    tab = Table(title=f"quasi-static {knee.name}, {quadriceps:g} N quadriceps")
    for col in ("flexion [deg]", "F_PT/F_Q", "PT arm [mm]", "EQ arm [mm]", "PT angle [deg]", "N_pf [N]", "M_hold [N m]"):
        tab.add_column(escape(col), justify="right")
    for _, r in table.iterrows():
        tab.add_row(f"{r['flexion']:.1f}", f"{r['PT_quad_ratio']:.3f}", f"{1e3 * r['PT_moment_arm']:.1f}",
                    f"{1e3 * r['quad_moment_arm']:.1f}", f"{r['PT_angle']:.1f}", f"{r['N_pf']:.0f}", f"{r['M_hold']:.2f}")
    out.print(tab)
    outside = table.loc[table["in_domain"] == 0, "flexion"].tolist()
    if outside:
        out.print(f"extrapolated: at flexion {', '.join(f'{f:g}' for f in outside)} deg a contact point lies beyond its "
                  "profile's domain (column in_domain = 0)")

    def figure():
        from .plots.patella import quasi_static_figure

        return quasi_static_figure(table, quadriceps)

    _study_outputs(table, out_file, plot, figure, {"package": "kneedyn", "version": __version__, "study": "quasi-static",
                                                    "quadriceps_N": quadriceps, "flexion_deg": angles,
                                                    "model": knee.to_dict()}, units)


@app.command()
@input_errors
def kick(
    preset: Annotated[Optional[str], typer.Option(help="Preset name (default knee-with-patella).")] = None,
    model: Annotated[Optional[Path], typer.Option("--model", help="A model TOML file with a [patella].")] = None,
    amplitudes: Annotated[str, typer.Option(help="Quadriceps pulse amplitudes [N]: a,b,c or start:stop:step.")] = "250,500,1000,2000",
    durations: Annotated[str, typer.Option(help="Pulse durations [s]: a,b,c or start:stop:step.")] = "0.005,0.01,0.02,0.05",
    out_file: Annotated[Path, typer.Option("--out", help="Table of the peaks (.csv).")] = Path("kick.csv"),
    plot: Annotated[Optional[Path], typer.Option(help="Figure of the peaks (.png, .svg or .pdf).")] = None,
) -> None:
    """Impulsive quadriceps pulses (a kick): the transient patellofemoral contact force peak
    against the pulse's amplitude and duration."""
    from ._version import __version__
    from .studies.patella import KICK_UNITS, kick as run_kick

    knee = resolve_model(preset or (None if model else "knee-with-patella"), model)
    amps, durs = _numbers(amplitudes, "--amplitudes", positive=True), _numbers(durations, "--durations", positive=True)
    if len(amps) * len(durs) > MAX_VALUES:
        raise KneedynError(f"--amplitudes, --durations: {len(amps) * len(durs):,} runs; at most {MAX_VALUES:,} in one command.")
    with out.status(f"{len(amps) * len(durs)} runs ..."):
        table = run_kick(knee, amps, durs)
    tab = Table(title=f"kick: {knee.name}")
    for col in ("amplitude [N]", "duration [ms]", "peak N_pf [N]", "at [ms]", "N_pf/A", "peak F_PT [N]", "stop"):
        tab.add_column(escape(col), justify="right")
    for _, r in table.iterrows():
        tab.add_row(f"{r['amplitude']:g}", f"{1e3 * r['duration']:g}", f"{r['peak_N_pf']:.0f}", f"{1e3 * r['t_peak_N_pf']:.2f}",
                    f"{r['peak_N_pf_per_quad']:.2f}", f"{r['peak_F_PT']:.0f}", r["status"].lower().replace("_", " "))
    out.print(tab)

    def figure():
        from .plots.patella import kick_figure

        return kick_figure(table)

    _study_outputs(table, out_file, plot, figure, {"package": "kneedyn", "version": __version__, "study": "kick",
                                                    "amplitudes_N": amps, "durations_s": durs, "model": knee.to_dict()},
                   KICK_UNITS)


@app.command()
@input_errors
def sensitivity(
    sweep_dir: Annotated[Path, typer.Argument(help="A finished sweep directory.")],
    plot: Annotated[Optional[Path], typer.Option(help="Bar chart file (default DIR/sensitivity.png).")] = None,
) -> None:
    """Sobol or Morris indices (SALib) of a finished sweep: a table and a bar chart."""
    from .solve.result import write_csv
    from .studies.sensitivity import analyze, plot_indices, study_metadata

    chart_path = plot or sweep_dir / "sensitivity.png"
    check_figure_path(chart_path, "--plot", "chart")
    table, notes = analyze(sweep_dir)
    if table.empty:
        for n in notes:
            out.print(f"[yellow]note:[/] {escape(n)}")
        fail("no output could be analysed.", code=1)
    write_csv(table, sweep_dir / "sensitivity.csv", {"sweep": study_metadata(sweep_dir), "analysis": "SALib"})
    chart = plot_indices(table, chart_path)
    tab = Table(title=f"Sensitivity indices: {sweep_dir}")
    for col in table.columns:
        tab.add_column(escape(col), justify="right" if col not in ("output", "parameter") else "left")
    for rec in table.itertuples(index=False):
        tab.add_row(*[f"{v:.3f}" if isinstance(v, float) else str(v) for v in rec])
    out.print(tab)
    for n in notes:
        out.print(f"[yellow]note:[/] {escape(n)}")
    out.print(f"wrote {sweep_dir / 'sensitivity.csv'} and {chart}")


@app.command()
@input_errors
def animate(
    result_file: Annotated[Path, typer.Argument(help="A result file written by kneedyn run (.csv or .parquet).")],
    out_file: Annotated[Path, typer.Option("--out", help="The animation (.gif).")] = Path("knee.gif"),
    fps: Annotated[int, typer.Option(help="Frames per second.")] = 20,
    slow_motion: Annotated[float, typer.Option(help="Seconds of film per second of motion.")] = 10.0,
    snapshot: Annotated[Optional[Path], typer.Option(help="Also draw the start, middle and end poses (.png/.svg).")] = None,
) -> None:
    """Animate a run: the knee, its ligaments (width ~ force) and the contact force."""
    from .model.knee import KneeModel
    from .plots.knee import animate as make_gif
    from .plots.knee import snapshots
    from .solve.result import read_result

    if not result_file.is_file():
        raise KneedynError(f"{result_file}: the result file does not exist.")
    if out_file.suffix.lower() != ".gif":
        raise KneedynError(f"--out: the animation is written as .gif, got {out_file.name!r}.")
    if fps < 1 or not slow_motion > 0:
        raise KneedynError("--fps must be >= 1 and --slow-motion > 0.")
    check_figure_path(snapshot, "--snapshot", "picture")
    res = read_result(result_file)
    if "time" not in res.table or "alpha" not in res.table:
        raise KneedynError(f"{result_file}: not the table of a run (kneedyn run --out); a quasi-static or study table has "
                           "no motion to animate.")
    model = KneeModel.from_dict(res.metadata["model"])
    t = res.table
    frames = float(t["time"].iloc[-1]) * slow_motion * fps
    if frames > MAX_FRAMES:
        raise KneedynError(f"--fps, --slow-motion: {frames:,.0f} frames; at most {MAX_FRAMES:,} fit in one animation "
                           "(lower --fps or --slow-motion).")
    make_gif(model, t, out_file, fps=fps, slow_motion=slow_motion)
    out.print(f"wrote {out_file} ({t['time'].iloc[-1]:.3f} s of motion)")
    if snapshot is not None:
        rows = [0, len(t) // 2, len(t) - 1]
        save_figure(snapshots(model, t, rows, [f"t = {t['time'].iloc[k]:.3f} s" for k in rows]), snapshot)


@app.command("export-opensim")
@input_errors
def export_opensim(
    preset: Annotated[Optional[str], typer.Option(help="Preset name (default: the motion's model, else moeinzadeh1983).")] = None,
    model: Annotated[Optional[Path], typer.Option("--model", help="A model TOML file in the preset format.")] = None,
    out_file: Annotated[Path, typer.Option("--out", help="The OpenSim model (.osim); the profile meshes (.obj) go beside it.")] = Path("knee.osim"),
    motion: Annotated[Optional[Path], typer.Option(help="A kneedyn result (.csv or .parquet) to export as a motion; "
                                                        "the model's coordinates are then prescribed by it.")] = None,
    motion_out: Annotated[Optional[Path], typer.Option(help="The motion file (.mot; default: --out with .mot).")] = None,
) -> None:
    """Write the knee as an OpenSim 4 model (and a kneedyn run as a motion that plays in it)."""
    from .extras import require
    from .model.knee import KneeModel
    from .solve.result import read_result

    osim = require("opensim")
    osim.Logger.removeFileSink()  # no opensim.log in the working directory
    osim.Logger.setLevelString("warn")
    if out_file.suffix.lower() != ".osim":
        raise KneedynError(f"--out: the OpenSim model must end in .osim, got {out_file.name!r}.")
    if motion_out is not None and motion is None:
        raise KneedynError("--motion-out: give --motion RESULT, the run to write as a motion.")
    if motion_out is not None and motion_out.suffix.lower() != ".mot":
        raise KneedynError(f"--motion-out: the motion must end in .mot, got {motion_out.name!r}.")
    result = None
    if motion is not None:
        if not motion.is_file():
            raise KneedynError(f"--motion: {motion} is not a file.")
        result = read_result(motion)
        ran = KneeModel.from_dict(result.metadata["model"])
    if preset is None and model is None and result is not None:
        knee = ran
    else:
        knee = resolve_model(preset, model)
        if result is not None and _geometry(knee) != _geometry(ran):
            raise KneedynError(f"--motion: {motion} was computed with another model ({ran.name!r}, other parameters); "
                               "drop --preset/--model to export the motion's own model.")
    from .osim_export import export

    t0 = time.perf_counter()
    written = export(knee.elements(), knee.name, out_file, result, motion_out)
    wall = time.perf_counter() - t0
    out.print(f"wrote {written['model']} and {len(written['meshes'])} profile meshes", highlight=False)
    if "motion" in written:
        out.print(f"wrote {written['motion']} ({written['rows']} rows; coordinates alpha [deg], x0, y0 [m]); "
                  f"the model's coordinates are prescribed by it", highlight=False, markup=False)
    out.print(f"export took {wall:.2f} s", highlight=False)


@app.command()
@input_errors
def calibrate(
    calibration_file: Annotated[Path, typer.Argument(help="Calibration TOML (parameters with bounds, targets).")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
) -> None:
    """Fit model parameters to target outputs (multi-start bounded least squares)."""
    import json

    from .studies.calibrate import calibrate as run_calibration
    from .studies.calibrate import load_calibration

    spec, base = load_calibration(calibration_file)
    with out.status("calibrating ..."):
        res = run_calibration(spec, base)
    if as_json:
        print(json.dumps({k: v for k, v in res.items() if k != "history"}, indent=2))
        return
    tab = Table(title=f"Calibration {res['name']}: {res['evaluations']} evaluations, cost {res['cost']:.4g}")
    for col in ("parameter", "start", "fitted", "bounds"):
        tab.add_column(col, justify="left" if col == "parameter" else "right")
    for name, p in res["parameters"].items():
        tab.add_row(name, f"{p['start']:.6g}", f"{p['fitted']:.6g}", escape(f"[{p['bounds'][0]:.6g}, {p['bounds'][1]:.6g}]"))
    out.print(tab)
    tt = Table(title="Targets")
    for col in ("load", "output", "target", "fitted", "residual / scale"):
        tt.add_column(col, justify="left" if col in ("load", "output") else "right")
    for t in res["targets"]:
        ld = t["load"]
        tt.add_row(f"{ld['shape']} {ld['amplitude']:g} N {ld['duration']:g} s", t["output"], f"{t['target']:.6g}",
                   f"{t['fitted']:.6g}", f"{t['residual_scaled']:+.3g}")
    out.print(tt)
    out.print(escape(res["message"]))


def verify_table(report: dict) -> Table:
    dts = sorted({r.get("dt_s", 1e-4) for r in report["cases"]})
    tab = Table(title=f"kneedyn verify: {report['model']} (Newmark dt = {', '.join(f'{d:g}' for d in dts)} s vs the independent reference)")
    cols = [("case", None, "{}"), ("stop", None, "{}"), ("Δflex [deg]", "d_flexion_deg", "{:.1e}"),
            ("Δxc [mm]", None, "{:.1e}"), ("Δx'c [mm]", None, "{:.1e}"), ("ΔN [N]", None, "{:.2f}"),
            ("ΔN/peak", "d_N_rel", "{:.2%}"), ("ΔF_lig [N]", None, "{:.2f}"), ("ΔF/peak", "d_Flig_rel", "{:.2%}"),
            ("order", "order", "{:.3f}"), ("energy", "energy_rel", "{:.1e}"), ("wall NM/ref [s]", None, "{}")]
    events = any(r.get("events") for r in report["cases"])
    if events:  # a rigid-unilateral knee: its lift-offs and impacts against the reference's
        cols.insert(-1, ("events, Δt [s]", "d_event_time_s", "{}"))
    for label, _, _ in cols:
        tab.add_column(escape(label), justify="right")
    for r in report["cases"]:
        cells = [r["case"], r["status"].lower().replace("_", " ").replace("flexion ", ""), r["d_flexion_deg"], r["d_xc_mm"], r["d_xpc_mm"], r["d_N_N"],
                 r["d_N_rel"], r["d_Flig_N"], r["d_Flig_rel"], r["order"], r["energy_rel"],
                 f"{r['wall_newmark_s']:.3f}/{r['wall_reference_s']:.3f}"]
        if events:
            cells.insert(-1, f"{r.get('events', 0)}, {r.get('d_event_time_s', 0.0):.1e}")
        text = []
        for (_label, key, fmt), v in zip(cols, cells):
            cell = fmt.format(v)
            if key is not None:
                cell = f"[green]{cell}[/]" if r["checks"][key] else f"[bold red]{cell}[/]"
            text.append(cell)
        tab.add_row(*text)
    return tab


from .cli_import import register as _register_import  # noqa: E402 (section-mesh, import-opensim)

_register_import(app)


def main() -> None:
    try:
        app()
    except KneedynError as exc:  # pragma: no cover - commands catch their own
        err.print(f"error: {exc}")
        sys.exit(2)
    finally:
        # the process ends here: its objects need no last garbage collection (Python's shutdown
        # traverses every one of them, the compiler's type registries included: 0.1-0.2 s of a
        # warm run); they are freed as the process exits, and open files were closed by then
        gc.freeze()


if __name__ == "__main__":
    main()

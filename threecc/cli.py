"""The ``threecc`` command-line tool: fit, simulate, endurance, presets.

Every problem with the input ends in a one-line message on stderr and exit status 2; an
unexpected failure inside the package gives exit status 1. Outputs are written to a temporary
file and renamed into place, and never over an input file.
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
import sys
import time
import warnings
from collections.abc import Callable, Sequence

import numpy as np

from threecc._csv import check_output, format_trajectories, read_csv
from threecc._fit import FIT_PARAMETERS
from threecc._params import Params, presets
from threecc.command_line import ArgumentParser, UsageError, run_command

CSV_HELP = """\
input CSV (comma-separated, UTF-8, one header row; column names case-insensitive):
  time       sample time, s, strictly increasing within each recording (required)
  load       target load, %MVC in [0, 100], held until the next row; or
  torque     joint torque, N·m, converted with --mvt (load = 100 torque / mvt)
             A blank load/torque cell continues the previous row's load, so a
             rating can sit at any time between load samples.
  borg       Borg CR10 rating (>= 0)                            (optional)
  MF, MA, MR observed fatigued / active / resting units, %MVC  (optional)
  recording  subject or condition id; rows with the same id form one recording
             sharing the fitted parameters                     (optional)
Blank cells (or NaN) in borg, MF, MA, MR mean "not observed".

example:
  time,load,borg
  0,30,
  60,0,3.5
  90,30,1

exit status: 0 done, 2 bad input or a fit that did not converge (one line on
stderr, no output written), 1 internal error. Outputs are written to a temporary
file and renamed into place, never over an input file.
"""

EXIT_INTERNAL = 1
PROGRESS_AFTER = 2.0  # seconds: shorter fits print no progress


def _pairs(text: str, option: str) -> dict[str, str]:
    pairs = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise UsageError(f"{option}: expected NAME=VALUE[,NAME=VALUE...], got {item!r}")
        pairs[name.strip()] = value.strip()
    return pairs


def _float(text: str, option: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"{option}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise UsageError(f"{option}: {text!r} is not finite")
    return value


def _params(args) -> tuple[Params, float]:
    """The preset with the --set and --recovery changes, and the Borg slope."""
    try:
        params = Params.preset(args.preset)
    except ValueError as error:
        raise UsageError(f"--preset: {error}") from None
    changes = {}
    slope = 0.3
    for name, value in _pairs(args.set or "", "--set").items():
        if name not in ("F", "R", "r", "LD", "LR", "slope"):
            raise UsageError(
                f"--set: unknown parameter {name!r}; choose from F, R, r, LD, LR, slope"
            )
        number = _float(value, f"--set {name}")
        if name == "slope":
            if number <= 0.0:
                raise UsageError(f"--set slope: must be positive, got {value}")
            slope = number
        else:
            changes[name] = number
    if getattr(args, "recovery", None):
        changes["recovery"] = args.recovery
    try:
        return params.replace(**changes), slope
    except ValueError as error:
        raise UsageError(f"--set: {error}") from None


class _Progress:
    """Prints fit progress to stderr once the fit has run for a couple of seconds."""

    def __init__(self, mode: str):
        self.mode = mode  # "auto", "always" or "never"
        self.start = time.perf_counter()
        self.last = -math.inf
        self.printed = False
        self.tty = sys.stderr.isatty()

    def __call__(self, count: int, rmse: float) -> None:
        now = time.perf_counter() - self.start
        if self.mode == "never" or (self.mode == "auto" and now < PROGRESS_AFTER):
            return
        if now - self.last < (0.5 if self.tty else 1.0) and self.mode == "auto":
            return
        self.last = now
        line = f"threecc fit: model evaluation {count}, RMSE {rmse:.6g}, {now:.1f} s"
        sys.stderr.write(("\r" + line) if self.tty else (line + "\n"))
        sys.stderr.flush()
        self.printed = True

    def close(self) -> None:
        if self.printed and self.tty:
            sys.stderr.write("\n")


def _plot_formats() -> set[str]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    return set(FigureCanvasAgg(Figure()).get_supported_filetypes())


def _check_plot_path(path: str, inputs: list[str]) -> None:
    check_output(path, inputs, "--plot")
    suffix = _suffix(path)
    formats = _plot_formats()
    if suffix not in formats:
        raise UsageError(
            f"--plot {path!r}: unknown image format {suffix or '(none)'!r}; use one of "
            + ", ".join(sorted(formats))
        )


def _figure_writer(figure, path: str):
    """A writer for :func:`_write_outputs` saving `figure` in the format of `path`."""
    suffix = _suffix(path)
    return lambda temporary: figure.savefig(temporary, format=suffix, dpi=120)


def _write_outputs(outputs: list[tuple[str, Callable[[str], None]]]) -> None:
    """Run each ``(path, write)`` through :func:`threecc.files.atomic_paths`: all or none."""
    from threecc.files import atomic_paths

    if not outputs:
        return
    current = None
    try:
        with atomic_paths(*(path for path, _ in outputs)) as written:
            for (path, write), target in zip(outputs, written, strict=True):
                current = path
                write(str(target))
            current = None
    except OSError as error:
        # A device written in place (ENOSPC from /dev/full) or a file system that filled up.
        where = current or error.filename or ", ".join(path for path, _ in outputs)
        raise UsageError(f"cannot write {where!r}: {error.strerror or error}") from None


def _recordings(table, slope_free: bool):
    from threecc._fit import Recording

    recordings = []
    for name, t, load, observed in zip(
        table.names, table.t, table.load, table.observations, strict=True
    ):
        label = name or None
        if not any(np.any(~np.isnan(values)) for values in observed.values()):
            which = f"recording {name!r}" if name else table.path
            raise UsageError(
                f"{which}: no observations; give at least one value in a borg, MF, MA or MR column"
            )
        recordings.append(Recording(t, load, name=label, **observed))
    return recordings


def _fit_figure(result):
    from matplotlib.figure import Figure

    kinds = list(result.rmse_by_kind)
    figure = Figure(figsize=(8, 2.2 + 2.8 * len(kinds)), layout="constrained")
    axes = figure.subplots(
        2 * len(kinds), 1, sharex=True, gridspec_kw={"height_ratios": [3, 1] * len(kinds)}
    )
    colours = [f"C{i % 10}" for i in range(len(result.names))]
    units = {"borg": "Borg CR10", "MF": "M_F (%MVC)", "MA": "M_A (%MVC)", "MR": "M_R (%MVC)"}
    several = len(result.names) > 1
    for row, kind in enumerate(kinds):
        top, bottom = axes[2 * row], axes[2 * row + 1]
        for i, (name, traj) in enumerate(zip(result.names, result.trajectories, strict=True)):
            prefix = f"{name}: " if several else ""
            if result.method == "euler" or traj.t.size >= 2000:
                # Euler is defined on its grid only; a dense grid needs no refinement.
                t, model = (
                    traj.t,
                    (result.slope * traj.MF if kind == "borg" else getattr(traj, kind)),
                )
            else:
                t = np.linspace(traj.t[0], traj.t[-1], 2000)
                model = result.predict(t, i, kind)
            top.plot(t, model, color=colours[i], lw=1.5, label=f"{prefix}model")
            mask = (result.kinds == kind) & (result.recording == i)
            # A dense recording as a line, a sparse one as markers.
            dense = mask.sum() > 200
            style = {"ls": "-" if dense else "none", "marker": "none" if dense else "o", "lw": 0.6}
            top.plot(
                result.times[mask],
                result.data[mask],
                ms=4,
                alpha=0.6 if dense else 1.0,
                color="k" if dense else colours[i],
                label=f"{prefix}data",
                **style,
            )
            bottom.plot(result.times[mask], result.residuals[mask], ms=3, color=colours[i], **style)
        bottom.axhline(0.0, color="0.5", lw=0.8)
        top.set_ylabel(units[kind])
        bottom.set_ylabel("residual")
        top.legend(fontsize="small", ncols=2 if several else 1)
    fitted = ", ".join(
        f"{name} = {result.values[name]:.4g} ± {result.stderr[name]:.2g}" for name in result.free
    )
    axes[0].set_title(f"{fitted}; RMSE {result.rmse:.3g}", fontsize="medium")
    axes[-1].set_xlabel("time (s)")
    return figure


def _run_fit(args) -> int:
    from threecc._fit import IdentifiabilityWarning, fit

    mvt = None if args.mvt is None else _float(args.mvt, "--mvt")
    if mvt is not None and mvt <= 0.0:
        raise UsageError(f"--mvt: must be positive, got {args.mvt}")
    for path, option in ((args.out, "--out"), (args.plot, "--plot")):
        if path is not None and option == "--out":
            check_output(path, [args.data], option)
    if args.plot is not None:
        _check_plot_path(args.plot, [args.data])
    if args.out is not None and args.plot is not None and args.out == args.plot:
        raise UsageError("--out and --plot name the same file")
    params, slope = _params(args)
    free = [name.strip() for name in args.free.split(",") if name.strip()]
    for name in free:
        if name not in FIT_PARAMETERS:
            close = difflib.get_close_matches(name, FIT_PARAMETERS, n=1, cutoff=0.5)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise UsageError(
                f"--free: unknown parameter {name!r}{hint}; choose from {', '.join(FIT_PARAMETERS)}"
            )
    if not free:
        raise UsageError(f"--free: name at least one of {', '.join(FIT_PARAMETERS)}")
    bounds = {}
    for name, value in _pairs(args.bounds or "", "--bounds").items():
        low, sep, high = value.partition(":")
        if not sep:
            raise UsageError(f"--bounds {name}: expected LOW:HIGH, got {value!r}")
        bounds[name] = (_float(low, f"--bounds {name}"), _float(high, f"--bounds {name}"))
    sigma = {
        name: _float(value, f"--sigma {name}")
        for name, value in _pairs(args.sigma or "", "--sigma").items()
    }
    confidence = _float(args.confidence, "--confidence")
    if not 0.0 < confidence < 1.0:
        raise UsageError(f"--confidence: must be in (0, 1), got {args.confidence}")
    if args.max_iter is not None and args.max_iter < 1:
        raise UsageError(f"--max-iter: must be a positive integer, got {args.max_iter}")
    table = read_csv(args.data, mvt=mvt)
    recordings = _recordings(table, "slope" in free)
    progress = _Progress("never" if args.quiet else ("always" if args.progress else "auto"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", IdentifiabilityWarning)
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            result = fit(
                recordings,
                free,
                params,
                slope=slope,
                bounds=bounds or None,
                backend=args.backend,
                method=args.method,
                sigma=sigma or None,
                confidence=confidence,
                hessian=args.hessian,
                max_iter=args.max_iter,
                callback=progress,
            )
        except ValueError as error:
            raise UsageError(str(error)) from None
        finally:
            progress.close()
    if not result.success:
        raise UsageError(
            f"the fit did not converge: {result.message} (try --max-iter, other starting "
            "values with --set, or fewer --free parameters)"
        )
    outputs = []
    if args.out is not None:
        document = {**result.to_dict(), "preset": args.preset, "data": args.data}
        document = json.dumps(document, indent=2, allow_nan=False)
        outputs.append((args.out, lambda path: _write_text(path, document + "\n")))
    if args.plot is not None:
        figure = _fit_figure(result)
        outputs.append((args.plot, _figure_writer(figure, args.plot)))
    _write_outputs(outputs)
    print(result.summary())
    for warning in caught:
        if issubclass(warning.category, IdentifiabilityWarning):
            print(f"threecc fit: warning: {warning.message}", file=sys.stderr)
    return 0


def _suffix(path: str) -> str:
    return path.rsplit(".", 1)[-1].lower() if "." in path else ""


def _write_text(path: str, text: str) -> None:
    with open(path, "w", encoding="utf-8", newline="\n") as handle:
        handle.write(text)


def _refined(traj, params: Params, method: str):
    """The trajectory on a fine grid for plotting (the load held between the samples)."""
    from threecc._simulate import simulate

    if method == "euler" or traj.t.size >= 2000:
        return traj  # Euler is defined on its own grid; a dense grid needs nothing more
    grid = np.union1d(traj.t, np.linspace(traj.t[0], traj.t[-1], 2000))
    load = traj.load[np.searchsorted(traj.t, grid, side="right") - 1]
    return simulate(grid, load, params, method=method)


def _simulate_figure(table, trajectories, params: Params, method: str):
    from matplotlib.figure import Figure

    n = len(trajectories)
    figure = Figure(figsize=(8, 1.0 + 2.6 * n), layout="constrained")
    axes = np.atleast_1d(figure.subplots(n, 1, sharex=True))
    for ax, name, traj in zip(axes, table.names, trajectories, strict=True):
        traj = _refined(traj, params, method)
        ax.step(traj.t, traj.load, where="post", color="0.5", ls="--", lw=1, label="target load")
        ax.plot(traj.t, traj.MA, label="M_A")
        ax.plot(traj.t, traj.MF, label="M_F")
        ax.plot(traj.t, traj.MR, label="M_R")
        ax.set_ylabel("%MVC")
        ax.set_ylim(-2, 102)
        if name:
            ax.set_title(name, fontsize="medium")
        ax.legend(fontsize="small", ncols=4)
    axes[-1].set_xlabel("time (s)")
    figure.suptitle(
        f"3CC-r: F = {params.F:g}, R = {params.R:g}, r = {params.r:g}, "
        f"L_D = {params.LD:g}, L_R = {params.LR:g} ({params.recovery} recovery)",
        fontsize="medium",
    )
    return figure


def _run_simulate(args) -> int:
    from threecc._simulate import simulate

    mvt = None if args.mvt is None else _float(args.mvt, "--mvt")
    if mvt is not None and mvt <= 0.0:
        raise UsageError(f"--mvt: must be positive, got {args.mvt}")
    if args.out is not None:
        check_output(args.out, [args.loads], "--out")
    if args.plot is not None:
        _check_plot_path(args.plot, [args.loads])
    if args.out is not None and args.plot is not None and args.out == args.plot:
        raise UsageError("--out and --plot name the same file")
    params, slope = _params(args)
    table = read_csv(args.loads, mvt=mvt)
    trajectories = []
    for t, load in zip(table.t, table.load, strict=True):
        try:
            trajectories.append(simulate(t, load, params, method=args.method))
        except ValueError as error:
            raise UsageError(str(error)) from None
    names = table.names if table.has_recording_column else None
    text = format_trajectories(trajectories, names=names, slope=slope)
    outputs = []
    if args.out is not None:
        outputs.append((args.out, lambda path: _write_text(path, text)))
    if args.plot is not None:
        figure = _simulate_figure(table, trajectories, params, args.method)
        outputs.append((args.plot, _figure_writer(figure, args.plot)))
    _write_outputs(outputs)
    if args.out is None:
        sys.stdout.write(text)
    return 0


def _run_endurance(args) -> int:
    from threecc._endurance import endurance_time

    params, _ = _params(args)
    loads = [_float(item.strip(), "--load") for item in args.load.split(",") if item.strip()]
    if not loads:
        raise UsageError("--load: give at least one load, e.g. --load 20,50,80")
    for load in loads:
        if not 0.0 <= load <= 100.0:
            raise UsageError(f"--load: {load:g} is outside [0, 100] %MVC")
    print(f"endurance times of {args.preset} ({params.threshold_load:.4g} %MVC held forever)")
    print(f"{'load (%MVC)':>12}  {'time (s)':>10}  {'(min:s)':>8}")
    for load in loads:
        seconds = float(endurance_time(load, params))
        if math.isinf(seconds):
            print(f"{load:>12g}  {'inf':>10}  {'held indefinitely':>8}")
        else:
            minutes, rest = divmod(seconds, 60.0)
            print(f"{load:>12g}  {seconds:>10.6g}  {int(minutes):>5d}:{rest:04.1f}")
    return 0


def _run_presets(args) -> int:
    from threecc._params import Params

    names = presets()
    width = max(len(name) for name in names)
    print(f"{'name':<{width}}  {'F':>8}  {'R':>8}  {'r':>6}  {'LD':>5}  {'LR':>5}  recovery")
    for name in names:
        p = Params.preset(name)
        print(
            f"{name:<{width}}  {p.F:>8g}  {p.R:>8g}  {p.r:>6g}  {p.LD:>5g}  {p.LR:>5g}  "
            f"{p.recovery}"
        )
    return 0


def _add_model_options(parser) -> None:
    parser.add_argument(
        "--preset",
        default="cheema2020",
        metavar="NAME",
        help="parameter set to start from (see `threecc presets`; default: %(default)s)",
    )
    parser.add_argument(
        "--set",
        metavar="NAME=VALUE,...",
        help="change parameters of the preset, e.g. r=15,slope=0.25 (names F, R, r, LD, LR, slope)",
    )
    parser.add_argument(
        "--recovery",
        choices=("active", "rest"),
        help="when r R applies: while relaxing (thesis) or only at zero load (Looft 2018)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``threecc`` tool."""
    from threecc._fit import BACKENDS, HESSIANS
    from threecc._simulate import METHODS

    parser = ArgumentParser(
        prog="threecc",
        description="The 3CC-r muscle fatigue model: fit parameters to Borg ratings or fatigue "
        "series, simulate load series, compute endurance times.",
        epilog="Run `threecc COMMAND --help` for each command's options and the CSV format.",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    commands.required = True

    fit = commands.add_parser(
        "fit",
        help="fit parameters to Borg ratings or an M_F/M_A/M_R series",
        description="Fit 3CC-r parameters (and the Borg slope) to the observations in DATA.\n"
        "Prints the fitted values with standard errors, confidence intervals and the RMSE;\n"
        "--out writes them as JSON (params, stderr, ci, rmse, success, message, ...).",
        epilog=CSV_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    fit.add_argument("data", metavar="DATA.csv", help="loads and observations (format below)")
    fit.add_argument(
        "--free",
        default="F,R",
        metavar="NAMES",
        help="parameters to fit, comma-separated, from F, R, r, LD, LR, slope "
        "(default: %(default)s)",
    )
    _add_model_options(fit)
    fit.add_argument("--mvt", metavar="N·m", help="maximum torque for a torque column")
    fit.add_argument(
        "--backend",
        choices=BACKENDS,
        default="scipy",
        help="scipy: least squares around the simulator, any --method; casadi: IPOPT with "
        "exact derivatives, --method exact or euler (default: %(default)s)",
    )
    fit.add_argument(
        "--hessian",
        choices=HESSIANS,
        default="exact",
        help="Hessian the casadi backend gives IPOPT (default: %(default)s)",
    )
    fit.add_argument(
        "--method",
        choices=METHODS,
        default="exact",
        help="simulation method; 'euler' reproduces explicit-Euler results (default: %(default)s)",
    )
    fit.add_argument("--bounds", metavar="NAME=LOW:HIGH,...", help="search bounds, e.g. r=1:30")
    fit.add_argument(
        "--sigma",
        metavar="KIND=VALUE,...",
        help="noise scale per kind of observation (borg, MF, MA, MR) when fitting several",
    )
    fit.add_argument("--confidence", default="0.95", help="CI level (default: %(default)s)")
    fit.add_argument("--max-iter", type=int, metavar="N", help="limit on evaluations/iterations")
    fit.add_argument("--out", metavar="FIT.json", help="write the result as JSON")
    fit.add_argument("--plot", metavar="FIT.png", help="plot data, fitted model and residuals")
    noise = fit.add_mutually_exclusive_group()
    noise.add_argument("--quiet", action="store_true", help="no progress messages")
    noise.add_argument(
        "--progress",
        action="store_true",
        help=f"report progress from the start (default: after {PROGRESS_AFTER:g} s)",
    )
    fit.set_defaults(run=_run_fit)

    simulate = commands.add_parser(
        "simulate",
        help="simulate the model for a load series",
        description="Simulate M_A, M_F, M_R (and the Borg estimate) for the loads in LOADS.\n"
        "Writes CSV with columns [recording,] time, load, MA, MF, MR, borg.",
        epilog=CSV_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    simulate.add_argument("loads", metavar="LOADS.csv", help="loads (format below)")
    _add_model_options(simulate)
    simulate.add_argument("--mvt", metavar="N·m", help="maximum torque for a torque column")
    simulate.add_argument("--method", choices=METHODS, default="exact", help="default: %(default)s")
    simulate.add_argument("--out", metavar="OUT.csv", help="write CSV here (default: stdout)")
    simulate.add_argument("--plot", metavar="OUT.png", help="plot loads and compartments")
    simulate.set_defaults(run=_run_simulate)

    endurance = commands.add_parser(
        "endurance",
        help="endurance times of constant loads",
        description="Seconds each constant load can be held from rest (closed form).",
    )
    _add_model_options(endurance)
    endurance.add_argument(
        "--load", required=True, metavar="L1,L2,...", help="loads in %%MVC, e.g. 20,50,80"
    )
    endurance.set_defaults(run=_run_endurance)

    listing = commands.add_parser("presets", help="list the published parameter sets")
    listing.set_defaults(run=_run_presets)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the tool; returns the exit status (0 success, 2 bad input, 1 internal error)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings():
            # Overflow and the like at extreme parameters end in inf or a refused result, both
            # reported in words; NumPy's warning text would only add a confusing line.
            warnings.simplefilter("ignore", RuntimeWarning)
            return run_command(f"threecc {args.command}", args.run, args)
    except BrokenPipeError:
        return 0
    except Exception as error:  # the tool's promise: no traceback, and a distinct status
        detail = str(error).splitlines()[0] if str(error) else ""
        print(
            f"threecc {args.command}: internal error: {type(error).__name__}: {detail} "
            "(please report it)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())

"""The ``semidamp`` command.

Bad input prints one readable message and exits with status 2; a solver that does not
converge exits with status 1. Files are written atomically: nothing half-written stays.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from semidamp.errors import ConvergenceError, InputError

EXIT_BAD_INPUT = 2
EXIT_NOT_CONVERGED = 1


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse's own usage errors: one line, status 2
        self.exit(EXIT_BAD_INPUT, f"semidamp: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="semidamp", description="Semi-active hydraulic dampers in periodic working environments.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    solve = commands.add_parser("solve", help="periodic steady state of one case and its summary")
    solve.add_argument("case", nargs="?", help="case file (TOML); omitted: the paper's Table 2 passive case")
    solve.add_argument("--json", action="store_true", help="print one JSON object (SI units)")
    solve.add_argument("--csv", metavar="FILE", help="write F_D, dp, flows, ... on a uniform azimuth grid")
    solve.add_argument("--plot", metavar="FILE", help="write a figure (PNG, SVG or PDF by extension)")
    reproduce = commands.add_parser("reproduce", help="regenerate the paper's Figs. 4-13, three figures beyond "
                                                     "it (14-16) and an HTML report")
    reproduce.add_argument("--out", metavar="DIR", default="semidamp-paper",
                           help="output folder (default: ./semidamp-paper)")
    reproduce.add_argument("--quiet", action="store_true", help="no progress bars")
    sweep = commands.add_parser("sweep", help="a parameter sweep to NetCDF (xarray), resumable")
    sweep.add_argument("study", help="study file (TOML): case tables or base = 'case.toml', and [sweep]")
    sweep.add_argument("--out", metavar="FILE", required=True, help="NetCDF output (.nc)")
    sweep.add_argument("--csv", metavar="FILE", help="also write a long table as CSV")
    sweep.add_argument("--workers", type=int, default=None, help="threads (default: every core)")
    sweep.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask distributed cluster (tcp://host:port)")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    opt = commands.add_parser("optimize", help="an optimal valve schedule under force and damping constraints")
    opt.add_argument("problem", help="problem file (TOML): [case], [design], [objective], [constraints]")
    opt.add_argument("--json", action="store_true", help="print one JSON object")
    opt.add_argument("--method", choices=("slsqp", "hhc"), default=None,
                     help="SLSQP with sensitivities (default) or the HHC iteration")
    ctl = commands.add_parser("control", help="closed-loop semi-active HHC of the damper in its rotor, as it "
                                              "would fly")
    ctl.add_argument("problem", help="rotor problem file (TOML): [case], [design], [objective], [constraints], "
                                     "[controller], [[flight]]")
    ctl.add_argument("--out", metavar="FILE", required=True, help="history as NetCDF (.nc)")
    ctl.add_argument("--plot", metavar="FILE", help="write the history as a figure (PNG, SVG or PDF)")
    show = commands.add_parser("showcase", help="the damper in its rotor: passive, best constant aperture and "
                                                "modulated schedules compared (table, figure, HTML)")
    show.add_argument("--out", metavar="DIR", default="semidamp-showcase", help="output folder")
    show.add_argument("--quiet", action="store_true", help="no progress lines")
    rotor = commands.add_parser("rotor", help="the damper on a blade: lag motion, damper loads, hub forces, lag "
                                              "damping")
    rotor.add_argument("case", nargs="?", help="case file (TOML) with a [rotor] table; omitted: the reference rotor "
                                               "with the Table 2 damper")
    rotor.add_argument("--json", action="store_true", help="print one JSON object (SI units, angles in rad)")
    rotor.add_argument("--csv", metavar="FILE", help="write zeta, F_D, the root shears, ... on an azimuth grid")
    rotor.add_argument("--plot", metavar="FILE", help="write a figure (PNG, SVG or PDF by extension)")
    fit = commands.add_parser("fit", help="identify damper parameters from test-rig records (force against "
                                          "displacement under periodic stroking)")
    fit.add_argument("fit_file", metavar="FIT.toml", help="fit file (TOML): case, [[test]] records, [parameters]")
    fit.add_argument("--json", action="store_true", help="print the report as one JSON object")
    fit.add_argument("--out", metavar="DIR", help="output folder (default: ./<fit file name>-fit)")
    fit.add_argument("--quiet", action="store_true", help="no progress bar")
    explore = commands.add_parser("explore", help="design a valve schedule by hand, live, in the browser")
    explore.add_argument("case", nargs="?", help="case file (TOML); omitted: Table 2 (a [rotor] case adds the lag "
                                                 "moment, hub loads and lag damping)")
    explore.add_argument("--port", type=int, default=5006, help="port on 127.0.0.1 (default 5006)")
    explore.add_argument("--no-browser", action="store_true", help="do not open a browser")
    return parser


def run_explore(args: argparse.Namespace) -> int:
    from semidamp.explore import serve

    if not 0 < args.port < 65536:
        raise InputError(f"--port {args.port}: must be in 1..65535.")
    serve(args.case, port=args.port, open_browser=not args.no_browser)
    return 0


def format_fit(result) -> str:
    lines = [f"fit                {'converged' if result.converged else 'NOT CONVERGED'}: {result.message} "
             f"({result.evaluations} evaluations, {len(result.starts)} start{'s' if len(result.starts) > 1 else ''})",
             "parameter                          value          std. error     95 % interval"]
    for p, v, s, (lo, hi) in zip(result.problem.parameters, result.values, result.stderr, result.ci95, strict=True):
        lines.append(f"  {p.key:<32} {v:<14.7g} {s:<14.3g} [{lo:.6g}, {hi:.6g}]")
    lines.append(f"rms force error    {result.rms_error:.4g} N over {len(result.per_test)} tests")
    for t in result.per_test:
        dropped = f", {t['cycles_dropped']} start-up cycles dropped" if t["cycles_dropped"] else ""
        lines.append(f"  {t['name']:<32} {t['rms_error_N']:10.4g} N ({100 * t['relative_rms_error']:.2f} % of peak)"
                     f"; {t['cycles_used']} cycle{'s' if t['cycles_used'] > 1 else ''}{dropped}")
    for warning in result.warnings:
        lines.append(f"warning            {warning}")
    return "\n".join(lines)


def run_fit(args: argparse.Namespace) -> int:
    from semidamp.studies.fit import fit, load_fit, write_fit

    out = Path(args.out) if args.out else Path(f"{Path(args.fit_file).stem}-fit")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: this is a file, not a folder.")
    problem = load_fit(args.fit_file)
    result = fit(problem, progress=not args.quiet)
    write_fit(result, out)
    print(json.dumps(result.to_dict(), indent=2) if args.json else format_fit(result))
    print(f"written            {out}/fitted_case.toml, fit_report.json and a figure per test", file=sys.stderr)
    if not result.converged:
        print(f"semidamp: the fit did not converge ({result.message}); the best point found is reported and "
              "written. Raise fit.max_evaluations or add starts.", file=sys.stderr)
        return EXIT_POINTS_FAILED
    return 0


def format_rotor(result) -> str:
    import numpy as np

    s, mode, r = result.damper, result.lag_mode, result.solution.report
    rotor = result.rotor
    lines = [
        f"case               {result.case.name}",
        f"rotor              {rotor.blades} blades at {rotor.frequency:g} Hz, lag frequency without damper "
        f"{rotor.lag_frequency:.4f}/rev",
        f"lag angle          mean {np.degrees(result.lag_angle.cos[0]):.4g} deg, "
        f"1R {np.degrees(result.lag_angle.amplitude[1]):.4g} deg",
        f"damper stroke      {1e3 * result.stroke_max:.4g} mm (max |y_P|)",
        f"damper peak force  {s.peak_force:12.6g} N",
        f"damper W_PC        {s.work_per_cycle:12.6g} J",
        f"lag mode           damping ratio {100 * mode.damping_ratio:.3f} %, {mode.frequency_per_rev:.4f}/rev, "
        f"|multiplier| {abs(mode.multiplier):.6f} ({'stable' if mode.stable else 'UNSTABLE'})",
        "hub forces         order   |H| [N]        |Y| [N]",
    ]
    for h in result.hub_forces:
        lines.append(f"                   {h['order']:5d}   {np.hypot(h['H_cos'], h['H_sin']):12.6g}   "
                     f"{np.hypot(h['Y_cos'], h['Y_sin']):12.6g}")
    lines.append(f"energy             relative residual {result.energy['relative_residual']:.1e} (aerodynamic work "
                 "= damper + structural)")
    lines.append(f"solver             {r.method} ({(r.integrator or '-').replace(' (compiled)', '')}): {r.message}")
    return "\n".join(lines)


def run_rotor(args: argparse.Namespace) -> int:
    from semidamp.cases import load_case
    from semidamp.rotor import solve_rotor

    csv_path = _check_output_path("--csv", args.csv, (".csv",)) if args.csv else None
    plot_path = _check_output_path("--plot", args.plot, (".png", ".svg", ".pdf")) if args.plot else None
    result = solve_rotor(load_case(args.case) if args.case else None)
    summary = result.to_dict()
    if csv_path:
        result.write_csv(csv_path)
    if plot_path:
        save_figure(result.plot(), plot_path)
    print(json.dumps(summary, indent=2) if args.json else format_rotor(result))
    if not result.lag_mode.stable:
        print(f"semidamp: the lag mode is unstable: Floquet multiplier |lambda| = {abs(result.lag_mode.multiplier):.6f}"
              " >= 1, so the periodic orbit is not what the rotor settles to.", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return 0


def _version() -> str:
    from semidamp import __version__

    return __version__


def _check_output_path(option: str, path: str, suffixes: tuple[str, ...]) -> Path:
    target = Path(path)
    if target.suffix.lower() not in suffixes:
        raise InputError(f"{option} {path}: the file name must end in {' or '.join(suffixes)}.")
    if not target.parent.exists() and str(target.parent) not in ("", "."):
        raise InputError(f"{option} {path}: the folder '{target.parent}' does not exist.")
    return target


def save_figure(fig, path: Path) -> None:
    """Save a Matplotlib figure atomically (temporary file, then rename)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent or ".")
    os.close(fd)
    try:
        fig.savefig(tmp, format=path.suffix.lstrip(".").lower(), dpi=150)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def format_summary(result) -> str:
    s = result.summary
    r = s.solver
    lines = [
        f"case               {result.case.name}",
        f"peak force         {s.peak_force:12.6g} N",
        f"max force          {s.max_force:12.6g} N  at psi = {s.azimuth_max_deg:7.2f} deg",
        f"min force          {s.min_force:12.6g} N  at psi = {s.azimuth_min_deg:7.2f} deg",
        f"work per cycle     {s.work_per_cycle:12.6g} J",
        f"energy identity    relative residual {s.energy['relative_residual']:.1e}",
        "harmonics          order   amplitude [N]   phase [deg]",
    ]
    # a harmonic below the solve's own accuracy (the even ones of a symmetric loop) has no
    # phase to speak of: its digits are the integrator's noise (the JSON and CSV keep them)
    rtol = r.rtol if r.rtol is not None and math.isfinite(r.rtol) else 0.0
    resolved = max(rtol, 1e-12) * abs(s.peak_force)
    for h in s.harmonics.to_list():
        phase = f"{h['phase_deg']:11.3f}" if h["amplitude"] > resolved else f"{'-':>11}"
        lines.append(f"                   {h['order']:5d}   {h['amplitude']:13.6g}   {phase}")
    integrator = (r.integrator or "-").replace(" (compiled)", "")
    lines.append(f"solver             {r.method} ({integrator}): {r.message}; {r.nfev} evaluations")
    return "\n".join(lines)


def run_solve(args: argparse.Namespace) -> int:
    from semidamp.api import solve
    from semidamp.cases import load_case

    csv_path = _check_output_path("--csv", args.csv, (".csv",)) if args.csv else None
    plot_path = _check_output_path("--plot", args.plot, (".png", ".svg", ".pdf")) if args.plot else None
    result = solve(load_case(args.case))
    summary = result.to_dict()  # computes everything before any file is written
    if csv_path:
        result.write_csv(csv_path)
    if plot_path:
        save_figure(result.plot(), plot_path)
    print(json.dumps(summary, indent=2) if args.json else format_summary(result))
    return 0


def run_reproduce(args: argparse.Namespace) -> int:
    from semidamp.report import reproduce

    target = Path(args.out)
    if target.exists() and not target.is_dir():
        raise InputError(f"--out {args.out}: this is a file, not a folder.")
    out = reproduce(target, progress=not args.quiet)
    print(f"wrote Figs. 4-16 (PNG, SVG, CSV) and {out / 'report.html'}")
    return 0


EXIT_POINTS_FAILED = 3


def run_sweep(args: argparse.Namespace) -> int:
    from semidamp.api import atomic_write_rows
    from semidamp.studies import load_study, sweep, to_long_table

    out = _check_output_path("--out", args.out, (".nc",))
    csv_path = _check_output_path("--csv", args.csv, (".csv",)) if args.csv else None
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers {args.workers}: must be >= 1.")
    study = load_study(args.study)
    client = None
    if args.scheduler:
        from distributed import Client

        try:
            client = Client(args.scheduler, timeout=5)
        except OSError as exc:
            raise InputError(f"--scheduler {args.scheduler}: cannot reach a Dask scheduler ({exc}).") from None
    try:
        dataset = sweep(study, out, workers=args.workers, progress=not args.quiet, executor=client)
    finally:
        if client is not None:
            client.close()
    if csv_path:
        header, *rows = to_long_table(dataset)
        atomic_write_rows(csv_path, header, rows)
    failed = int(dataset.attrs["failed_points"])
    resumed = int(dataset.attrs["resumed_points"])
    if resumed:
        print(f"resumed {resumed} of {study.size} points from checkpoints")
    print(f"{study.size} points, {study.size - failed} converged, {failed} failed; wrote {out}")
    if failed:
        messages = dataset["message"].values.ravel()
        shown = [m for m in messages if m != "ok"][:3]
        for message in shown:
            print(f"  {message}", file=sys.stderr)
        if failed > len(shown):
            print(f"  ... and {failed - len(shown)} more (see the 'message' variable)", file=sys.stderr)
        return EXIT_POINTS_FAILED
    return 0


def _is_rotor_problem(path: str) -> bool:
    from semidamp.cases import read_toml

    data = read_toml(Path(path), "problem file")
    case = data.get("case", {})
    if isinstance(case, str):
        case = read_toml(Path(path).parent / case if not Path(case).is_absolute() else Path(case), "case file")
    objective = data.get("objective", {}).get("minimize")
    return "rotor" in case or objective in ("damper_peak_force", "damper_amplitude", "hub_force")


def run_optimize_rotor(args: argparse.Namespace) -> int:
    from semidamp.studies.rotor_hhc import optimize_rotor

    if args.method not in (None, "slsqp"):
        raise InputError("a rotor problem is optimised with SLSQP; its closed-loop HHC is `semidamp control`.")
    result = optimize_rotor(args.problem)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
    else:
        print(f"method             slsqp: {result.message}")
        print(f"objective          {result.objective:.6g} (passive {result.passive_objective:.6g})")
        print(f"damper peak force  {result.damper_peak_force:.6g} N")
        print(f"hub force          {result.hub_force:.6g} N (N_b/rev)")
        print(f"lag damping ratio  {result.lag_damping_ratio:.5f}")
        print(f"stroke             {1e3 * result.stroke_max:.4g} mm")
        print(f"feasible           {result.feasible} (largest violation {result.violation:.3g})")
        print(f"design             {json.dumps(result.design)}")
    return 0 if result.feasible else EXIT_POINTS_FAILED


def run_control(args: argparse.Namespace) -> int:
    from semidamp.studies.rotor_hhc import control

    out = _check_output_path("--out", args.out, (".nc",))
    plot_path = _check_output_path("--plot", args.plot, (".png", ".svg", ".pdf")) if args.plot else None
    history = control(args.problem, out=out)
    if plot_path:
        from semidamp import plotting

        save_figure(plotting.plot_control(history), plot_path)
    objective = history["objective"].values
    print(f"updates            {objective.size - 1} every {history.attrs['wait_revolutions']} revolutions "
          f"({history.attrs['estimation']} T-matrix)")
    print(f"objective          {objective[0]:.6g} -> {objective[-1]:.6g} N^2")
    print(f"lag damping ratio  {history['lag_damping_ratio'].values.min():.5f} (lowest)")
    print(f"history            {out}")
    return 0


def run_showcase(args: argparse.Namespace) -> int:
    from semidamp.showcase import showcase

    result = showcase(args.out, quiet=args.quiet)
    print("schedule             damper peak [N]  % passive   hub N_b/rev [N]  % passive   lag damping")
    for r in result["rows"]:
        print(f"{r['schedule']:<20} {r['damper_peak_force_N']:15.6g}  {100 * r['damper_load_fraction_of_passive']:8.1f}"
              f"   {r['hub_force_NbR_N']:15.6g}  {100 * r['hub_force_fraction_of_passive']:8.1f}"
              f"   {100 * r['lag_damping_ratio']:8.2f} %")
    print(f"written            {args.out}/showcase.html, .csv, .json, .png, .svg")
    return 0


def run_optimize(args: argparse.Namespace) -> int:
    from semidamp.studies.optimize import optimize

    if _is_rotor_problem(args.problem):
        return run_optimize_rotor(args)
    result = optimize(args.problem, method=args.method)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
    else:
        print(f"method             {result.method}: {result.message}")
        print(f"objective          {result.objective:.6g}")
        print(f"peak force         {result.peak_force:.6g} N")
        print(f"work per cycle     {result.work_per_cycle:.6g} J")
        print(f"feasible           {result.feasible} (largest violation {result.violation:.3g})")
        print(f"activity           {json.dumps(result.activity)}")
    return 0 if result.feasible else EXIT_POINTS_FAILED


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    commands = {"solve": run_solve, "reproduce": run_reproduce, "sweep": run_sweep, "optimize": run_optimize,
                "rotor": run_rotor, "control": run_control, "showcase": run_showcase,
                "fit": run_fit, "explore": run_explore}
    try:
        return commands[args.command](args)
    except InputError as exc:
        print(f"semidamp: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ConvergenceError as exc:
        print(f"semidamp: not converged: {exc}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    except OSError as exc:
        print(f"semidamp: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("semidamp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

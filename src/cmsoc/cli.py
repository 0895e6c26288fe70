"""``cmsoc-place``: a thin command line over the public API (:mod:`cmsoc`).

Exit status: 0 done, 2 bad input (one message naming the file and the field
or option), 130 interrupted (Ctrl-C), 1 anything else.  With ``--json``
exactly one JSON object goes to stdout.

Start-up is kept light: this module imports typer only; each subcommand
imports the stages it needs (numpy, scipy, matplotlib, clarabel, casadi, pandas
load only where they are used).  Command-line flags replace settings with
:func:`dataclasses.replace`; an error about a setting the user gave as a flag
names the flag.  Each command builds one view of its result (:mod:`cmsoc.report.views`) and prints its
``lines()`` or, with ``--json``, its ``to_dict()``: no result is formatted here.

Every number printed carries its unit or is a dimensionless quantity named as such (λ, residuals,
relative differences, utilisations, indices): κ in kg^(n_a/2) and J in J·s, derived in
:mod:`cmsoc.report.plots`; tests/test_real_units.py walks the output of every subcommand.  Long
work (the search's groups, the cases of ``control`` and ``verify``) draws ``rich`` progress bars on
stderr when stdout and stderr are terminals, never with ``--quiet`` (:mod:`cmsoc.progress`); stdout
is the same with and without them.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import sys
from contextlib import contextmanager
from enum import Enum
from pathlib import Path
from typing import Optional

import typer

from . import choices
from .errors import InputError

app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                  help="CMSOC design tool: modes, structural stage (λ, κ), placement search, control, "
                       "maneuvers and verification.")

def _version(value: bool) -> None:
    if value:
        from . import __version__
        sys.stdout.write(f"cmsoc-place {__version__}\n")
        raise typer.Exit(0)


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="print the version and exit")):
    """CMSOC design tool: modes, structural stage (λ, κ), placement search, control, maneuvers and verification."""


# -- options with a fixed set of values: typer lists them and rejects others (exit 2) --
# Built from the one list of each choice (cmsoc.choices, which imports nothing: start-up stays light).
def _choices(name: str, values: tuple[str, ...]) -> type[Enum]:
    return Enum(name, {v: v for v in values}, type=str)


Route = _choices("Route", choices.CONTROL_ROUTES)
VerifyMethod = _choices("VerifyMethod", choices.VERIFICATION_METHODS)
ManeuverMethod = _choices("ManeuverMethod", choices.MANEUVER_METHODS)
SearchMethod = _choices("SearchMethod", choices.SEARCH_METHODS)
Objective = _choices("Objective", choices.SEARCH_OBJECTIVES)


ConfigArg = typer.Argument(..., help="TOML configuration file", show_default=False)
JsonOpt = typer.Option(False, "--json", help="print one JSON object on stdout")
CaseOpt = typer.Option(None, "--case", help="one case (default: every case)")
PlotsOpt = typer.Option(None, "--plots", help="write PNG and SVG figures to DIR")
QuietOpt = typer.Option(False, "--quiet", help="no progress bar")


def _emit(view, as_json: bool) -> None:
    """Print ``view`` (a :mod:`cmsoc.report.views` object): its ``to_dict()`` as one JSON object with
    ``--json``, else its ``lines()``."""
    from .interrupts import check
    check()                          # an interrupt a library swallowed: no result is printed
    if as_json:
        from .jsonout import dumps
        sys.stdout.write(dumps(view.to_dict()) + "\n")
    else:
        sys.stdout.write("\n".join(view.lines()).rstrip() + "\n")


def _positive(config: Path, **flags) -> None:
    from .tolerances import MAGNITUDE_LIMIT
    for name, v in flags.items():
        if v is not None and not 1.0 / MAGNITUDE_LIMIT <= v <= MAGNITUDE_LIMIT:
            raise InputError(f"--{name.replace('_', '-')}", f"must be a finite positive number (at most "
                                                           f"{MAGNITUDE_LIMIT:.0e}), got {v}", file=config.name)


@contextmanager
def _flags(given: dict[str, str], file: str | None = None):
    """Errors about the settings fields in ``given`` (field -> flag) name the flag the user gave
    (and ``file``, the configuration, unless they name a file already)."""
    try:
        yield
    except InputError as err:
        if err.field in given:
            raise InputError(given[err.field], err.message, file=err.file or file) from None
        raise


def _load(config: Path):
    from .config import load_study
    from .model.plausibility import printed
    from .threads import single_threaded_blas

    single_threaded_blas()          # small dense problems: threads cost more than they give
    with printed():                 # implausible values (a unit mistake): "warning: <file>: <field>: ..." once each
        return load_study(config)


def _cases(study, config: Path, name: str | None, default: str | None = None):
    if name or default:
        return [study.case(name or default)]
    if not study.cases:
        raise InputError("cases", "the configuration has no [[cases]]", file=config.name)
    return list(study.cases)


def _save(figs: dict, folder: Path, prefix: str) -> None:
    from .interrupts import check
    check()
    from .report.files import save_figure
    from .report.plots import close
    try:
        for key, fig in figs.items():
            save_figure(fig, folder / f"{prefix}_{key}")
    finally:
        close(figs)


def _dangling_link(folder: Path) -> str | None:
    """Why ``folder`` (or a folder above it) is a symbolic link to nothing, or None: writing there would
    create the link's target, a path outside the output the option names."""
    path = Path(folder)
    for p in (path, *path.parents):
        try:
            if p.is_symlink() and not p.exists():
                target = os.readlink(p)
                return (f"{p} is a symbolic link to {target}, which does not exist; cmsoc does not create a link's "
                        "target: give a folder, or a link to an existing folder")
        except (OSError, ValueError):
            return None                      # folder_problem says what is wrong with such a path
    return None


def _check_plots(config: Path, plots: Path | None) -> None:
    """Refuse an unusable --plots folder before any work is done."""
    if plots is None:
        return
    from .report.files import folder_problem
    problem = _dangling_link(plots) or folder_problem(plots)
    if problem:
        raise InputError("--plots", problem, file=config.name)


REPORT_FILES = (".png", ".svg", ".csv", ".md", ".html")


def _check_report_folder(config: Path, folder: Path) -> None:
    """The report folder is replaced as a whole: refuse one that holds other files (they would be lost),
    or that cannot be created or written, before any work is done."""
    from .report.files import folder_problem
    problem = _dangling_link(folder) or folder_problem(folder, REPORT_FILES, "report files")
    if problem:
        raise InputError("--out", problem, file=config.name)


@contextmanager
def _plot_folder(config: Path, plots: Path):
    """A temporary folder for the figures that replaces ``plots`` as a whole when the block ends."""
    from .report.files import replaced_folder
    try:
        with replaced_folder(plots) as tmp:
            yield tmp
    except OSError as err:
        raise InputError("--plots", f"cannot write the figures to {plots}: {err.strerror or err}",
                         file=config.name) from None


@app.command()
def modes(config: Path = ConfigArg, count: Optional[int] = typer.Option(None, "--count", help="modes to compute"),
          plots: Optional[Path] = typer.Option(None, "--plots", help="write the mode shapes (PNG and SVG) to DIR"),
          as_json: bool = JsonOpt):
    """Natural frequencies, mass-normalised modes and strain-energy shares of member actuators."""
    from .modal import member_strain_energy

    study = _load(config)
    _check_plots(config, plots)
    if count is not None and count < 1:
        raise InputError("--count", f"must be a positive integer, got {count}", file=config.name)
    from .analysis import analysis

    an = analysis(study)
    m = an.compute_modes(count, field="--count") if count is not None else an.modes
    if plots is not None:
        from .report.structure import mode_shape_figures
        with _plot_folder(config, plots) as folder:
            _save(mode_shape_figures(study.model, m, m.count, list(study.actuators.values()), title=study.title),
                  folder, "modes")
    from .report.views import ModesView

    shares, skipped = member_strain_energy(study.model, m, study.actuators)
    view = ModesView.build(study.model, m, study.actuators, shares, skipped, _f06_comparison(study, m),
                           title=study.title, label=config.name)
    _emit(view, as_json)


def _f06_comparison(study, m):
    """The deck's REAL EIGENVALUES table against the computed modes (``[model] f06``), or None."""
    path = getattr(getattr(study.model, "spec", None), "f06", None)
    if path is None:
        return None
    import numpy as np

    from .model.f06 import compare_modes, read_real_eigenvalues

    w2 = np.asarray(m.omega, float) ** 2
    if m.n_rigid and m.rigid_omega2 is not None:
        w2[:m.n_rigid] = m.rigid_omega2                  # the rigid modes' ω² as solved: compared absolutely
    try:
        return compare_modes(w2, read_real_eigenvalues(path, field="model.f06"))
    except InputError as err:
        raise err.with_file(study.name) from None


@app.command()
def structural(config: Path = ConfigArg, case: Optional[str] = CaseOpt, as_json: bool = JsonOpt):
    """λ, κ, B̂, Ā and B̄a of each case's actuator set (structural stage, §3.2)."""
    from .cases import structural_case
    from .report.views import StructuralView

    study = _load(config)
    results = [(c.name, structural_case(study, c)) for c in _cases(study, config, case)]
    _emit(StructuralView(tuple(results)), as_json)


@app.command()
def control(config: Path = ConfigArg, case: Optional[str] = CaseOpt, plots: Optional[Path] = PlotsOpt,
            t_end: Optional[float] = typer.Option(None, "--t-end", help="plot horizon [s]"),
            route: Route = typer.Option(Route.riccati, "--route", help="riccati (b) or operator (a); the other cross-checks"),
            quiet: bool = QuietOpt, as_json: bool = JsonOpt):
    """Closed-loop poles, settling times, peak forces, cost and gains (control stage, §3.3)."""
    from .cases import control_case, output_matrix

    study = _load(config)
    _positive(config, t_end=t_end)
    _check_plots(config, plots)
    from .progress import each
    results = [(c, control_case(study, c, route=route.value))
               for c in each(_cases(study, config, case), "control stage", "cases", quiet)]
    if plots is not None:
        from .report.plots import control_figures
        with _plot_folder(config, plots) as folder:
            for c, r in each(results, "figures", "cases", quiet):
                if r.law is not None:
                    names, rows = output_matrix(study, c)
                    horizon = t_end or c.control.t_end or min(1.5 * (r.t_ef or 1.0), 1e3)
                    _save(control_figures(r, horizon, names, rows), folder, c.name)
    from .report.views import ControlView
    _emit(ControlView.build(results), as_json)


@app.command()
def search(config: Path = ConfigArg, top: Optional[int] = typer.Option(None, "--top", help="sets through the control stage"),
           out: Optional[str] = typer.Option(None, "--out", help="report folder (default reports/<config name>)",
                                             metavar="DIR"),
           method: Optional[SearchMethod] = typer.Option(None, "--method", help="how each group is searched"),
           objective: Optional[Objective] = typer.Option(None, "--objective", help="score = |ln λ| + ln κ, or κ"),
           time_limit: Optional[float] = typer.Option(None, "--time-limit", help="seconds per group (branch and bound)"),
           scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler tcp://host:port (exhaustive and branch-and-bound routes)"),
           workers: Optional[int] = typer.Option(None, "--workers", help="local Dask worker processes (exhaustive and branch-and-bound routes)"),
           resume: bool = typer.Option(False, "--resume", help="continue an interrupted exhaustive run from its checkpoint"),
           quiet: bool = typer.Option(False, "--quiet", help="no progress bar (estimates of long runs are still shown)"),
           as_json: bool = JsonOpt):
    """Placement search: rank actuator sets by λ and κ, prove the best (or bound the gap), run the best
    through the control stage."""
    from .placement.search import run_search
    from .report.search_report import write_search_report

    study = _load(config)
    if study.search is None:
        raise InputError("search", "the configuration has no [search] section", file=config.name)
    flags = {"top": top, "method": method.value if method else None,
             "objective": objective.value if objective else None, "time_limit": time_limit, "scheduler": scheduler,
             "workers": workers}
    given = {k: v for k, v in flags.items() if v is not None}
    names = {f"search.{k}": f"--{k.replace('_', '-')}" for k in given}
    with _flags(names, config.name):            # SearchSettings checks the flags' values as it checks the file's
        study = dataclasses.replace(study, search=dataclasses.replace(study.search, **given))
    if out is not None and not out.strip():
        raise InputError("--out", f"must name a folder, got {out!r}", file=config.name)
    folder = Path(out) if out is not None else Path("reports") / config.stem
    _check_report_folder(config, folder)
    from .progress import Progress
    with _flags(names | {"--resume": "--resume"}, config.name), Progress(quiet) as bar:
        result = run_search(study, progress=bar, checkpoint=folder.parent / f".{folder.name}.checkpoint" if resume or
                            study.search.scheduler or study.search.workers > 1 else None, resume=resume)
    from .engine.checkpoint import discard_checkpoints
    from .report.files import replaced_folder
    from .report.search_view import SearchView

    view = SearchView.build(result, study.model, study.actuators)        # one presentation model, four renderings
    try:
        with replaced_folder(folder) as tmp:       # an interrupted run leaves the old report or the new one
            write_search_report(result, tmp, study=study, view=view)
    except OSError as err:
        raise InputError("--out", f"cannot write the report to {folder}: {err.strerror or err}",
                         file=config.name) from None
    discard_checkpoints(folder.parent / f".{folder.name}.checkpoint")     # the run completed: they have served
    from .report.views import SearchCommandView
    _emit(SearchCommandView(view, folder, config.name), as_json)


@app.command()
def verify(config: Path = ConfigArg, case: Optional[str] = CaseOpt,
           modes_nv: Optional[int] = typer.Option(None, "--modes", help="n_v ≥ n_m modes in the transient model"),
           method: Optional[VerifyMethod] = typer.Option(None, "--method", help="modal (exact) or newmark (full model)"),
           dt: Optional[float] = typer.Option(None, "--dt", help="time step [s]"),
           t_end: Optional[float] = typer.Option(None, "--t-end", help="duration [s]"),
           load_step: Optional[float] = typer.Option(None, "--load-step", help="sample the force every h s (piecewise linear)"),
           plots: Optional[Path] = PlotsOpt, quiet: bool = QuietOpt, as_json: bool = JsonOpt):
    """Verification stage: control forces on the n_v-mode or full FE model, errors, spillover."""
    from .cases import verify_case
    from .config import VerificationSettings

    study = _load(config)
    flags = {"modes": modes_nv, "method": method.value if method else None, "dt": dt, "t_end": t_end,
             "load_step": load_step}
    given = {k: v for k, v in flags.items() if v is not None}
    names = {"modes": "--modes", "method": "--method", "dt": "--dt", "t_end": "--t-end", "load_step": "--load-step"}
    flagged = {f"verification.{k}": names[k] for k in given}
    with _flags(flagged, config.name):        # VerificationSettings checks the flags' values as the file's
        settings = dataclasses.replace(study.verification or VerificationSettings(), **given)
    _check_plots(config, plots)
    cases = _cases(study, config, case, (study.verification or VerificationSettings()).case)
    from .progress import Progress, each
    from .report.views import VerifyView

    def verified(folder: Path | None):
        """One case at a time: verified, its figures saved, then only what the view prints is kept
        (VerifyView.summarised drops the histories), so the memory is one case's, not every case's."""
        with _flags(flagged, config.name), Progress(quiet, unit="steps", transient=True) as steps:
            for c in each(cases, f"verification ({settings.method})", "cases", quiet):
                r = verify_case(study, c, settings, progress=steps.task(f"{c.name}: Newmark")
                                if settings.method == "newmark" else None)
                if folder is not None and len(r.times):
                    from .report.plots import verification_figures
                    _save(verification_figures(r), folder, r.name)
                yield r
                del r                     # not held while the next case is verified

    if plots is None:
        view = VerifyView.summarised(verified(None))
    else:
        with _plot_folder(config, plots) as folder:
            view = VerifyView.summarised(verified(folder))
    _emit(view, as_json)


@app.command()
def maneuver(config: Path = ConfigArg, case: Optional[str] = typer.Option(None, "--case", help="case (default [maneuver].case)"),
             horizon: Optional[float] = typer.Option(None, "--horizon", help="t_f [s]"),
             method: Optional[ManeuverMethod] = typer.Option(None, "--method", help="exact, collocation or qp"),
             plots: Optional[Path] = PlotsOpt, as_json: bool = JsonOpt):
    """Finite-horizon open-loop maneuver to rest at t_f (§4.2): exact, CasADi collocation, or QP with limits."""
    from .cases import maneuver_case
    from .config import ManeuverSettings

    study = _load(config)
    given = {k: v for k, v in (("horizon", horizon), ("method", method.value if method else None)) if v is not None}
    flagged = {f"maneuver.{k}": f"--{k}" for k in given}
    with _flags(flagged, config.name):        # ManeuverSettings checks the flags' values before any work
        settings = dataclasses.replace(study.maneuver or ManeuverSettings(), **given)
    _check_plots(config, plots)
    with _flags(flagged, config.name):
        r = maneuver_case(study, study.case(case) if case else None, sweep=plots is not None, **given)
    if plots is not None and r.feasible and r.solution is not None:
        from .report.plots import maneuver_figures
        with _plot_folder(config, plots) as folder:
            _save(maneuver_figures(r, force_limit=settings.force_limit, output_limits=settings.output_limits),
                  folder, r.name)
    from .report.views import ManeuverView
    _emit(ManeuverView(r, explicit_weights=r.peak_forces is not None and study.case(r.name).control.explicit_weights),
          as_json)


@app.command()
def export(config: Path = ConfigArg,
           out: str = typer.Option(..., "--out", help="folder for M.mtx, K.mtx, dofs.csv, nodes.csv, "
                                                      "elements.csv and model.toml", metavar="DIR"),
           as_json: bool = JsonOpt):
    """Write the model's M and K (Matrix Market), DOF map, nodes, elements and a [model] snippet."""
    from .model.export import export_model, export_texts

    study = _load(config)
    if not study.model.has_dofs:
        raise InputError("model.type", f"an {study.model.kind} model has no matrices to export", file=config.name)
    if not out.strip():
        raise InputError("--out", "must name a folder, got ''", file=config.name)
    folder = Path(out)
    from .report.files import folder_problem
    problem = _dangling_link(folder) or folder_problem(folder, None, "exported files")
    if problem:
        raise InputError("--out", problem, file=config.name)
    _refuse_overwriting_inputs(config, folder, export_texts(study.model))
    try:
        files = export_model(study.model, folder)
    except OSError as err:
        raise InputError("--out", f"cannot write {folder} ({err.strerror or err})", file=config.name) from None
    from .report.views import ExportView
    _emit(ExportView.build(study.model, folder, files, title=study.title, label=config.name), as_json)


MODEL_FILE_KEYS = ("mass", "stiffness", "damping", "dofs", "nodes", "elements")


def _files_read(config: Path) -> list[Path]:
    """The files a run of ``config`` reads: the configuration and a matrices model's files."""
    import tomllib

    out = [config]
    try:
        model = tomllib.loads(config.read_text(encoding="utf-8")).get("model", {})
    except (OSError, ValueError):
        return out
    if isinstance(model, dict):
        out += [config.parent / model[k] for k in MODEL_FILE_KEYS if isinstance(model.get(k), str)]
    return out


def _refuse_overwriting_inputs(config: Path, folder: Path, texts: dict) -> None:
    """Nothing the run read is ever overwritten: refuse an export folder where a file to be written is
    one of the run's inputs (``--out`` naming the configuration's own folder, for example)."""
    import os

    read = [f for f in _files_read(config) if f.exists()]
    for name in texts:
        target = folder / name
        if target.exists() and any(os.path.samefile(target, f) for f in read):
            raise InputError("--out", f"{target} is a file this run reads; the export would overwrite it: "
                                      "choose another folder", file=config.name)


def _usage_message(err, args: list[str]) -> str:
    """A click usage error (bad option value: click lists the allowed ones) naming the config file; a
    command name that is none of ours is named as such, with the closest command (not blamed on the file)."""
    command = next((a for a in args if not a.startswith("-")), None)
    names = sorted(_command().commands) if hasattr(_command(), "commands") else []
    if command is not None and names and command not in names:
        import difflib
        close = difflib.get_close_matches(command, names, n=1, cutoff=0.5)
        hint = f"did you mean '{close[0]}'? " if close else ""
        return f"no such command '{command}': {hint}(the commands: {', '.join(names)})"
    text = getattr(err, "format_message", lambda: str(err))()
    if args and args[0].startswith("-") and command in names:      # an option before the command: not the file's
        return f"{text}: options follow the command (cmsoc-place {command} {args[0]} ...)"
    config = next((a for a in args[1:] if not a.startswith("-") and a.endswith(".toml")), None)
    return f"{Path(config).name}: {text}" if config else text


def _empty_config_argument(argv: list[str]) -> bool:
    """``cmsoc-place <command> ""``: Path("") would silently mean the working folder."""
    return len(argv) >= 2 and not argv[0].startswith("-") and argv[1] == ""


@functools.cache
def _command():
    """The click command of ``app``, built once per process (typer builds it anew on every call,
    re-reading every signature: 8 ms a run for a notebook or test that calls :func:`main` often)."""
    return typer.main.get_command(app)


def _quiet_numerical_warnings() -> None:
    """The console script's stderr holds progress and one error line: floating-point and ill-conditioning
    warnings of numpy/scipy and matplotlib's layout remarks are left out (the stages report what they
    mean as diagnostics: a badly conditioned horizon, a residual, an inaccurate route)."""
    import warnings
    warnings.simplefilter("ignore", RuntimeWarning)      # scipy's LinAlgWarning among them (a subclass):
    warnings.filterwarnings("ignore", category=UserWarning, module="matplotlib")    # no scipy import here


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (see the module docstring).  In process as from
    the console script, numerical warnings stay off stderr for the run; the caller's warning filters
    are restored afterwards."""
    import warnings

    args = list(sys.argv[1:] if argv is None else argv)
    from . import interrupts
    interrupts.reset()
    if argv is None:                       # the console script: the process is ours
        interrupts.install()
    with warnings.catch_warnings():
        _quiet_numerical_warnings()
        return _main(args)


def _main(args: list[str]) -> int:
    try:
        if _empty_config_argument(args):
            raise InputError(None, "the configuration file name is empty", file="(empty path)")
        status = _command()(args=args, standalone_mode=False, prog_name="cmsoc-place")
        if status == 130:                 # typer turns KeyboardInterrupt into Exit(130) and returns its code
            sys.stderr.write("interrupted\n")
            return 130
        if isinstance(status, int) and not isinstance(status, bool) and status:
            return status
    except InputError as err:
        sys.stderr.write(f"error: {err}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130
    except typer.Exit as e:
        return e.exit_code
    except typer.Abort:                   # click turns Ctrl-C at a prompt into Abort
        sys.stderr.write("interrupted\n")
        return 130
    except RecursionError:
        sys.stderr.write("error: the input is nested too deeply\n")
        return 2
    except Exception as err:  # noqa: BLE001  the last line of defence: a bug, reported as one
        if type(err).__name__ == "NoArgsIsHelpError":  # bare ``cmsoc-place``: the help, no error line
            sys.stdout.write(err.format_message().rstrip() + "\n")
            return 0
        if getattr(err, "exit_code", None) == 2:      # click usage errors: bad option, missing argument
            sys.stderr.write(f"error: {_usage_message(err, args)}\n")
            return 2
        import traceback
        traceback.print_exc()
        sys.stderr.write(f"error: internal error ({type(err).__name__}: {err}); please report it\n")
        return 1
    return 0


def run() -> None:
    """Console-script entry point.

    BLAS and OpenMP start with one thread (set before numpy loads, unless the user set them):
    thread start-up alone costs more than the small dense problems of a command; the few large
    ones (:func:`cmsoc.threads.blas_threads`) raise the limit for themselves.
    """
    import os
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    raise SystemExit(main())


if __name__ == "__main__":  # pragma: no cover
    run()

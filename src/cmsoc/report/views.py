"""One presentation object per command: built once from the stage's result, rendered two ways.

Each view is a small frozen dataclass made from what a stage returned (the modes, the structural
results of the cases, the control, verification or maneuver results, the files an export wrote, a
search's :class:`~cmsoc.report.search_view.SearchView`), with

* ``lines()`` — the command's terminal text, one string per line;
* ``to_dict()`` — exactly the object ``--json`` prints (the results' own ``to_dict()`` where they
  have one).

The command line (:mod:`cmsoc.cli`) parses, calls the public API, builds the view and prints one of
the two: no number is formatted there, so the terminal and the JSON cannot drift apart and a notebook
gets the same text as the console.  Nothing here computes a result; every view reads one.  Numbers
carry their units (tests/test_real_units.py walks the output of every command).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

NAMES_SHOWN = 8          # a diagnostic lists at most this many actuator names; longer lists are counted by kind

EXPLICIT_WEIGHTS_NOTE = ("(J in J·s reads explicit weights in the units of the energy form (2.8): Qd in s⁻², "
                         "Qv dimensionless, R in s²)")


def _num(v) -> str:
    """'0.005049', or '-' for a missing value."""
    return "-" if v is None else f"{v:.4g}"


def skipped_line(names: list[str], actuators: dict) -> str:
    """'400 vector actuators: no strain-energy share (not members of the model: V1, V2, V3, …, V400)';
    with several kinds '403 actuators (400 vector, 3 between): …' (a long list of names would fill the
    terminal; the JSON diagnostic names every one)."""
    kinds: dict[str, int] = {}
    for n in names:
        kind = getattr(actuators.get(n), "kind", "other")
        kinds[kind] = kinds.get(kind, 0) + 1
    counted = (f"{len(names)} {next(iter(kinds))} actuators" if len(kinds) == 1 else
               f"{len(names)} actuators (" + ", ".join(f"{k} {kind}" for kind, k in
                                                       sorted(kinds.items(), key=lambda kv: -kv[1])) + ")")
    return (f"{counted}: no strain-energy share (not members of the model: "
            f"{', '.join(names[:3])}, …, {names[-1]})")


# -- modes ----------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ModesView:
    """``modes``: the natural frequencies, the members' strain-energy shares, the f06 comparison and
    the notes about the model (massless DOFs, rigid-body modes, what an import could not give)."""

    title: str | None
    label: str                            # the configuration's file name (the header without a title)
    n_dof: int | None
    modes: object                         # modal.Modes
    shares: dict                          # actuator -> % of each mode's strain energy
    f06: object | None                    # model.f06.ModeComparison, or None without [model] f06
    notes: tuple[str, ...]                # the first names the actuators without a share, if any
    rigid_note: str | None                # what the rigid-body modes are, or None without
    skipped_summary: str | None           # the counted form of a long list of actuators without a share

    @classmethod
    def build(cls, model, modes, actuators: dict, shares: dict, skipped: list[str], f06=None,
              title: str | None = None, label: str = "") -> ModesView:
        """The view of ``modes`` of ``model``: ``shares`` and ``skipped`` as
        :func:`cmsoc.modal.member_strain_energy` returns them, ``f06`` the deck's comparison."""
        m = modes
        notes = []
        if skipped:
            notes.append(f"not members of the model, no strain-energy share: {', '.join(skipped)}")
        summary = skipped_line(skipped, actuators) if len(skipped) > NAMES_SHOWN else None
        if model.has_dofs and model.mesh is not None and getattr(model, "element_stiffness", None) is None:
            notes.append("no strain-energy shares: the imported model has no element matrices")
        if m.n_condensed:
            notes.append(f"{m.n_condensed} of the {model.n_dof} DOFs carry no mass and are condensed statically: "
                         f"at most {model.n_dof - m.n_condensed} modes")
        notes += list(getattr(model, "notes", ()))
        rigid = None
        if m.n_rigid:
            from ..structural import rigid_body_note
            rigid = rigid_body_note(model, range(m.n_rigid), m)
        return cls(title, label, model.n_dof, m, shares, f06, tuple(notes), rigid, summary)

    @property
    def residuals(self):
        m = self.modes
        return m.residuals if m.residuals is not None else [0.0] * m.count

    @property
    def diagnostic(self) -> str | None:
        """Every note joined (the rigid-body note first); with rigid modes a string, possibly empty."""
        text = "; ".join(self.notes) or None
        if self.modes.n_rigid:
            text = "; ".join(d for d in (self.rigid_note, text) if d)
        return text

    def to_dict(self) -> dict:
        """``modes --json``."""
        m = self.modes
        return {"title": self.title, "n_dof": self.n_dof, "n_massless": m.n_condensed, "solver": m.solver,
                "n_rigid": m.n_rigid, "residual": m.residual,
                "rigid": ({"tolerance_omega2": m.rigid_tol, "matrix_rtol": m.matrix_rtol,
                           "omega2": [float(w) for w in m.rigid_omega2]} if m.n_rigid and m.rigid_omega2 is not None
                          else None),
                "f06": self.f06.to_dict() if self.f06 is not None else None,
                "modes": [{"index": i + 1, "omega": w, "frequency_hz": f, "residual": float(r),
                           "route": m.route[i] if m.route else m.solver}
                          for i, (w, f, r) in enumerate(zip(m.omega, m.frequency_hz, self.residuals))],
                "strain_energy": self.shares,
                "diagnostic": self.diagnostic}

    def lines(self) -> list[str]:
        """The table of modes, the shares, the f06 comparison and the notes (a long list of actuators
        without a share counted, not named)."""
        m = self.modes
        lines = [(f"{self.title or self.label}: {self.n_dof or 'analytic'} DOFs, {m.count} modes "
                  f"({m.solver}, max residual {m.residual:.1e})"),
                 f"{'mode':>4} {'omega [rad/s]':>14} {'f [Hz]':>10} {'residual':>9}"]
        lines += [f"{i + 1:>4} {w:>14.4f} {f:>10.4f} {r:>9.1e}"
                  for i, (w, f, r) in enumerate(zip(m.omega, m.frequency_hz, self.residuals))]
        if self.shares:
            lines.append("strain energy [% of mode]: " + "  ".join(f"m{i + 1}" for i in range(m.count)))
            lines += [f"  {n:<10} " + "  ".join(f"{p:.4g}" for p in v) for n, v in self.shares.items()]
        if self.f06 is not None:
            lines += self.f06.lines()
        if self.diagnostic:
            lines.append(self.diagnostic if self.skipped_summary is None else
                         "; ".join(d for d in [self.rigid_note, self.skipped_summary, *self.notes[1:]] if d))
        return lines


# -- structural -----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class StructuralView:
    """``structural``: λ, κ and the actuators of each case, with the unit of κ for each n_a shown."""

    cases: tuple                          # (case name, structural.StructuralResult) per case

    def to_dict(self) -> dict:
        """``structural --json``: one :func:`cmsoc.stage_results.structural_dict` per case."""
        from ..stage_results import structural_dict
        return {"cases": [structural_dict(name, r) for name, r in self.cases]}

    def lines(self) -> list[str]:
        lines = [f"{'case':<10} {'n_m':>3} {'n_a':>3} {'lambda':>12} {'kappa [kg^(n_a/2)]':>18}  actuators / diagnostic"]
        fmt = lambda v, w: f"{v:{w}.4g}" if v is not None else f"{'-':>{w}}"
        for name, r in self.cases:
            lines.append(f"{name:<10} {r.n_modes:>3} {r.n_actuators:>3} {fmt(r.rate_parameter, 12)} "
                         f"{fmt(r.effort_parameter, 18)}  {' '.join(r.actuators)}"
                         + (f"  [{r.diagnostic}]" if r.diagnostic else ""))
        n_as = sorted({r.n_actuators for _, r in self.cases if r.effort_parameter is not None})
        if n_as:
            from .plots import KAPPA_UNIT_NOTE, kappa_unit
            lines.append(KAPPA_UNIT_NOTE + "; here " + ", ".join(f"n_a = {n}: {kappa_unit(n)}" for n in n_as))
        return lines


# -- control --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ControlView:
    """``control``: the closed-loop poles, settling, t_ef, J, peak forces and strokes of each case."""

    cases: tuple                          # results.ControlCase per case
    explicit_weights: bool = False        # a solved case gives Qd, Qv, R as numbers: say in which units J reads

    @classmethod
    def build(cls, pairs) -> ControlView:
        """The view of ``pairs`` of (case, :class:`~cmsoc.stage_results.ControlCase`)."""
        pairs = list(pairs)
        return cls(tuple(r for _, r in pairs),
                   any(c.control.explicit_weights for c, r in pairs if r.law is not None))

    def to_dict(self) -> dict:
        """``control --json``: each case's own ``to_dict()``."""
        return {"cases": [r.to_dict() for r in self.cases]}

    def lines(self) -> list[str]:
        lines = []
        for r in self.cases:
            lines.append(f"{r.name}: " + ("  ".join(f"mode {p.mode}: α={p.alpha:.4g} s⁻¹ β={p.beta:.4g} rad/s"
                                                    for p in r.poles) or "no solution"))
            if r.law is not None:
                if r.output_settling:
                    lines.append("  3 % settling of the outputs (read off the trajectory): " + ", ".join(
                        f"{o} {_num(v)} s" if v is not None else f"{o} does not move"
                        for o, v in r.output_settling.items()) + f"  (3.5/α_min: {r.t_ef:.4g} s)")
                lines.append(f"  t_ef = {r.t_ef:.4g} s   J = {r.cost:.4g} J·s   peak |F|: " +
                             ", ".join(f"{a} = {f:.4g} N" for a, f in zip(r.structural.actuators, r.peak_forces)) +
                             "   peak stroke: " + ", ".join(f"{a} = {e:.4g} m" for a, e in
                                                         zip(r.structural.actuators, r.peak_strokes)) +
                             (f"   (routes agree to {r.route_agreement:.1e} relative)"
                              if r.route_agreement is not None else ""))
            if r.diagnostic:
                lines.append(f"  [{r.diagnostic}]")
        if self.explicit_weights:
            lines.append(EXPLICIT_WEIGHTS_NOTE)
        return lines


# -- verify ---------------------------------------------------------------------------------------
def verification_error(r) -> str:
    """'max |verification − control stage| 0.005049 m at 7.ux, 15.32 % of the control stage's largest
    |output| 0.03296 m (at 38.uy)': the error, where, and what it is relative to."""
    from .plots import unit

    if r.max_abs_error is None or not len(r.times):
        return f"no transient (outputs {', '.join(r.outputs)})"
    err = np.abs(np.asarray(r.response) - np.asarray(r.control_response)).max(axis=0)
    peak = np.abs(np.asarray(r.control_response)).max(axis=0)
    at, top = r.outputs[int(np.argmax(err))], r.outputs[int(np.argmax(peak))]
    text = f"max |verification − control stage| {_num(r.max_abs_error)} {unit(at)[1:-1]} at {at}"
    if r.max_rel_error is None:
        return text + " (the control stage's outputs stay at 0)"
    return (text + f", {100 * r.max_rel_error:.4g} % of the control stage's largest |output| "
                   f"{_num(float(peak.max()))} {unit(top)[1:-1]} (at {top})")


@dataclass(frozen=True, eq=False)
class VerifyView:
    """``verify``: each case's error against the control stage, residual modes and closed loop.

    Neither the text nor the JSON needs the time histories but for the error line (where the error is
    largest, against which output): :meth:`summarised` forms that line while a case's histories exist and
    keeps the case without them, so a command holds one case's histories at a time (4 million samples a
    case at ``--dt 1e-7``: every case held at once took 2–3 GiB).
    """

    cases: tuple                          # results.VerificationCase per case (without histories: summarised)
    errors: tuple = ()                    # verification_error of each case, formed before its histories went

    @classmethod
    def summarised(cls, results) -> VerifyView:
        """The view of ``results`` (any iterable, consumed one case at a time, e.g. a generator that
        verifies and plots each case): each case's error line is formed, then the case is kept without its
        times, responses and passive response (the JSON and the other lines read none of them)."""
        cases, errors = [], []
        for r in results:
            errors.append(verification_error(r))
            cases.append(_without_histories(r))
            del r                         # not held while the iterable computes the next case
        return cls(tuple(cases), tuple(errors))

    def to_dict(self) -> dict:
        """``verify --json``: each case's own ``to_dict()``."""
        return {"cases": [r.to_dict() for r in self.cases]}

    def lines(self) -> list[str]:
        lines = []
        for k, r in enumerate(self.cases):
            error = self.errors[k] if self.errors else verification_error(r)
            lines.append(f"{r.name}: {r.method}, {r.n_modes_model} modes; {error}")
            for mode, f, amp in r.residual_modes:
                lines.append(f"  residual mode {mode}: {f:.4g} Hz, amplitude {amp:.3g} m·√kg (modal)")
            if r.closed_loop is not None:
                status = ("stable" if r.closed_loop.stable else
                          "marginally stable (undamped residual modes)" if r.closed_loop.marginal else "UNSTABLE")
                lines.append(f"  closed loop ({r.n_modes_model} modes): {status}, max Re = "
                             f"{r.closed_loop.max_real_part:.4g} s⁻¹")
            if r.diagnostic:
                lines.append(f"  [{r.diagnostic}]")
        return lines


def _without_histories(r):
    """``r`` (a VerificationCase) with empty times and responses: what a summarised view keeps."""
    from dataclasses import replace

    empty = np.zeros((0, len(r.outputs)))
    return replace(r, times=np.zeros(0), control_response=empty, response=empty,
                   passive_response=None if r.passive_response is None else empty)


# -- maneuver -------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ManeuverView:
    """``maneuver``: the peak forces, J and outputs of the maneuver, its agreement with the reference,
    the shortest feasible horizon."""

    result: object                        # results.ManeuverCase
    explicit_weights: bool = False        # the case gives Qd, Qv, R as numbers: say in which units J reads

    def to_dict(self) -> dict:
        """``maneuver --json``: the result's own ``to_dict()``."""
        return self.result.to_dict()

    def lines(self) -> list[str]:
        r = self.result
        lines = [f"{r.name}: {r.method} maneuver to rest at t_f = {r.horizon:g} s" + ("" if r.feasible else ": INFEASIBLE")]
        if r.peak_forces is not None:
            from .plots import unit
            lines.append("  peak |F|: " + ", ".join(f"{a} = {v:.4g} N" for a, v in zip(r.actuators, r.peak_forces)) +
                         f"   J = {r.cost:.6g} J·s")
            if len(r.outputs):
                lines.append("  max |output|: " + ", ".join(f"{o} = {v:.4g} {unit(o)[1:-1]}"
                                                            for o, v in zip(r.outputs, r.max_abs_outputs)))
        for k, a in (r.agreement or {}).items():
            cost_rel = "-" if a["cost_rel"] is None else f"{a['cost_rel']:.1e}"
            lines.append(f"  vs {k} ({a['intervals']} intervals): peak force {a['peak_force_rel']:.1e}, "
                         f"cost {cost_rel} (relative)")
        if r.shortest_horizon is not None:
            lines.append(f"  shortest feasible t_f for the limits: {r.shortest_horizon:.4g} s")
        if r.diagnostic:
            lines.append(f"  [{r.diagnostic}]")
        if r.peak_forces is not None and self.explicit_weights:
            lines.append(EXPLICIT_WEIGHTS_NOTE)
        return lines


# -- export ---------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ExportView:
    """``export``: the files written and the [model] snippet to use them with."""

    title: str | None
    label: str                            # the configuration's file name
    folder: Path
    files: tuple                          # the paths written
    n_dof: int
    n_nodes: int | None

    @classmethod
    def build(cls, model, folder, files, title: str | None = None, label: str = "") -> ExportView:
        return cls(title, label, Path(folder), tuple(files), model.n_dof,
                   model.mesh.n_nodes if model.mesh is not None else None)

    def to_dict(self) -> dict:
        """``export --json``."""
        return {"title": self.title, "out": str(self.folder), "files": [str(f) for f in self.files],
                "n_dof": self.n_dof, "n_nodes": self.n_nodes}

    def lines(self) -> list[str]:
        return [f"{self.label}: {self.n_dof} DOFs exported to {self.folder}: " + ", ".join(f.name for f in self.files),
                f"use it with the [model] table of {self.folder / 'model.toml'}"]


# -- search ---------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SearchCommandView:
    """``search``: the :class:`~cmsoc.report.search_view.SearchView` (which also renders ranking.csv and
    the report) with the report's folder, in the same two renderings as the other commands."""

    view: object                          # report.search_view.SearchView
    folder: Path                          # where the report was written
    label: str                            # the configuration's file name

    def to_dict(self) -> dict:
        """``search --json``: the view's JSON with the report's folder."""
        return dict(self.view.json, report=str(self.folder))

    def lines(self) -> list[str]:
        return self.view.terminal(self.folder, self.label)

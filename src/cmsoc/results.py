"""Results of a configured case through the stages, with their plain forms.

Each result is a small frozen dataclass holding the numbers of one stage and
the objects behind them (the control law, the solution), with

* ``to_dict()`` — plain Python (lists, floats, ``None`` for undefined values):
  exactly the object the command line prints with ``--json``;
* ``to_frame()`` — a :class:`pandas.DataFrame` of the result's table (poles,
  responses, forces), for notebooks.

pandas is imported only when ``to_frame`` is called.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from . import control as ctl
from .jsonout import plain
from .structural import StructuralResult


def _g(v) -> str:
    return "–" if v is None else f"{v:.4g}"


def _frame(rows):
    import pandas as pd
    return pd.DataFrame(rows)


def structural_dict(name: str, r: StructuralResult) -> dict:
    """The structural stage of a case as plain data (``structural --json``)."""
    return plain({"name": name, "actuators": list(r.actuators), "n_modes": r.n_modes,
                  "n_actuators": r.n_actuators, "lambda": r.rate_parameter, "kappa": r.effort_parameter,
                  "B_hat": r.B_hat, "A_bar": r.A_bar, "B_a_bar": r.B_a_bar, "diagnostic": r.diagnostic})


def structural_frame(results: dict[str, StructuralResult]):
    """One row per case: n_m, n_a, λ, κ, actuators, diagnostic."""
    return _frame([{"case": name, "n_modes": r.n_modes, "n_actuators": r.n_actuators, "lambda": r.rate_parameter,
                    "kappa": r.effort_parameter, "actuators": " ".join(r.actuators), "diagnostic": r.diagnostic}
                   for name, r in results.items()])


@dataclass(frozen=True, eq=False, kw_only=True)
class ControlCase:
    """Everything the control stage reports for one case (§3.3)."""

    name: str
    structural: StructuralResult
    problem: ctl.ModalProblem | None = None
    law: ctl.ControlLaw | None = None
    x0: np.ndarray
    poles: tuple[ctl.Pole, ...] = ()
    peak_forces: np.ndarray | None = None
    peak_times: np.ndarray | None = None
    peak_strokes: np.ndarray | None = None                     # m: peak elongation b_jᵀq of each actuator
    cost: float | None = None
    dof_gains: tuple[np.ndarray, np.ndarray] | None = None     # G_d, G_v (3.22), n_a × n_dof
    dof_labels: tuple[str, ...] | None = None                  # the columns of G_d, G_v ("27.ux")
    sensor_gains: np.ndarray | None = None                     # G (A.7)
    observability_rank: int | None = None
    observability_condition: float | None = None
    route_agreement: float | None = None                       # max relative pole difference (a) vs (b)
    outputs: tuple[str, ...] = ()                              # output DOFs of the case
    output_rows: np.ndarray | None = None                      # their rows over x = (η, η̇)
    diagnostics: tuple[str, ...] = ()

    @property
    def solved(self) -> bool:
        return self.law is not None

    @property
    def settling_times(self) -> list[float]:
        return [p.settling_time for p in self.poles]

    @property
    def t_ef(self) -> float | None:
        return max(self.settling_times) if self.poles else None

    @property
    def diagnostic(self) -> str | None:
        return "; ".join(self.diagnostics) or None

    @cached_property
    def output_settling(self) -> dict | None:
        """Output -> the last time it is outside 3 % of its peak [s] (read off the trajectory, as the thesis
        reads the gantry's trolley), beside t_ef = 3.5/α_min; None without outputs or a solution."""
        if self.law is None or self.output_rows is None or not len(self.outputs):
            return None
        return {o: ctl.output_settling_time(self.flow, row) for o, row in zip(self.outputs, self.output_rows)}

    closed_loop_flow: ctl.Flow | None = None                   # the flow the stage already decomposed

    @cached_property
    def flow(self) -> ctl.Flow:
        """The closed-loop flow, decomposed once (peaks, states, forces, settling all use it)."""
        return self.closed_loop_flow or ctl.Flow(self.law.closed_loop, self.x0)

    @cached_property
    def signed_peak_forces(self) -> tuple[np.ndarray, np.ndarray]:
        """(max_t F_a(t), max_t −F_a(t)) per actuator [N], each ≥ 0: for a member actuator (F_a > 0 pushes
        its ends apart) the peak compressive and the peak tensile force; the larger is ``peak_forces``."""
        from .capacity import peak_signed

        return peak_signed(self.flow, -self.law.gains, self.peak_forces)

    # time histories, closed form on any grid
    def states(self, t) -> np.ndarray:
        return self.flow.states(t)

    def forces(self, t) -> np.ndarray:
        """F_a(t), (len t, n_a)."""
        return -self.states(t) @ self.law.gains.T

    def modal_controls(self, t) -> np.ndarray:
        """U(t) = B̂ F_a(t), (len t, n_m)."""
        return -self.states(t) @ self.law.modal_gains.T

    def to_dict(self) -> dict:
        """Plain data, as ``control --json`` prints it per case."""
        st = self.structural
        ok = self.solved
        acts = list(st.actuators)
        return plain({
            "name": self.name, "actuators": acts, "lambda": st.rate_parameter, "kappa": st.effort_parameter,
            "poles": [{"mode": p.mode, "alpha": p.alpha, "beta": p.beta} for p in self.poles],
            "settling_times": self.settling_times, "t_ef": self.t_ef,
            "output_settling_times": self.output_settling,
            "peak_forces": dict(zip(acts, self.peak_forces)) if ok else None,
            "peak_times": dict(zip(acts, self.peak_times)) if ok else None,
            "stroke": dict(zip(acts, self.peak_strokes)) if ok and self.peak_strokes is not None else None,
            "cost": self.cost,
            "modal_gains": ({"modes": list(range(1, self.law.gd.shape[1] + 1)), "actuators": acts,
                             "gd": self.law.gd, "gv": self.law.gv} if ok else None),
            "gains": ({"dofs": list(self.dof_labels or ()), "actuators": acts, "Gd": self.dof_gains[0],
                       "Gv": self.dof_gains[1]} if ok and self.dof_gains else None),
            "sensor_gains": self.sensor_gains,
            "observability": ({"rank": self.observability_rank, "condition": self.observability_condition}
                              if self.observability_rank is not None else None),
            "initial_state": self.x0,
            "route": self.law.route if ok else None, "accuracy": self.law.accuracy if ok else None,
            "route_agreement": self.route_agreement,
            "diagnostic": self.diagnostic,
        })

    def to_frame(self):
        """One row per controlled mode: α, β, settling time [s]."""
        return _frame([{"case": self.name, "mode": p.mode, "alpha": p.alpha, "beta": p.beta,
                        "settling_time": p.settling_time} for p in self.poles])

    def _repr_html_(self) -> str:
        from .notebook import frame_html
        peaks = ("–" if self.peak_forces is None else
                 ", ".join(f"{a} {v:.4g} N" for a, v in zip(self.structural.actuators, self.peak_forces)))
        return frame_html(self.to_frame(), f"control case {self.name}: J = {_g(self.cost)} J·s, peak |F|: {peaks}",
                          [self.diagnostic])


@dataclass(frozen=True, eq=False, kw_only=True)
class VerificationCase:
    """The verification stage of one case: the control forces on the n_v-mode or full model."""

    name: str
    method: str
    n_modes_model: int
    outputs: tuple[str, ...]
    times: np.ndarray
    control_response: np.ndarray        # (n_t, n_out): the control stage, q = Φ_nm η
    response: np.ndarray                # (n_t, n_out): the verification model under the control forces
    passive_response: np.ndarray | None = None  # same initial state, no control (Figure 5-11's thin line)
    max_abs_error: float | None = None
    max_rel_error: float | None = None
    residual_modes: tuple[tuple[int, float, float], ...] = ()   # (mode, f [Hz], free-vibration amplitude)
    closed_loop: object | None = None       # verify.ClosedLoop on the n_v-mode model
    closed_loop_full: object | None = None  # on the full model (small models with sensors)
    control: ControlCase | None = None
    diagnostics: tuple[str, ...] = ()

    @classmethod
    def failed(cls, name: str, method: str, n_modes_model: int, outputs: tuple[str, ...], control: ControlCase,
               diagnostics) -> VerificationCase:
        """A verification that could not run (no control law, degenerate transient): no histories, the reason."""
        empty = np.zeros((0, len(outputs)))
        return cls(name=name, method=method, n_modes_model=n_modes_model, outputs=outputs, times=np.zeros(0),
                   control_response=empty, response=empty, control=control, diagnostics=tuple(diagnostics))

    @property
    def diagnostic(self) -> str | None:
        return "; ".join(self.diagnostics) or None

    def to_dict(self) -> dict:
        """Plain data, as ``verify --json`` prints it per case."""
        return plain({"name": self.name, "method": self.method, "n_modes_model": self.n_modes_model,
                      "outputs": list(self.outputs), "max_abs_error": self.max_abs_error,
                      "max_rel_error": self.max_rel_error,
                      "residual_modes": [{"mode": m, "frequency_hz": f, "amplitude": a}
                                         for m, f, a in self.residual_modes],
                      "closed_loop": _loop_dict(self.closed_loop),
                      "closed_loop_full_model": _loop_dict(self.closed_loop_full),
                      "diagnostic": self.diagnostic})

    def to_frame(self):
        """Time histories: t [s], then per output the control-stage and the verification response [m]."""
        data = {"t": self.times}
        for j, o in enumerate(self.outputs):
            data[f"{o} control"] = self.control_response[:, j]
            data[f"{o} {self.method}"] = self.response[:, j]
        return _frame(data)

    def _repr_html_(self) -> str:
        from .notebook import frame_html
        return frame_html(self.to_frame(), f"verification of {self.name} ({self.method}, {self.n_modes_model} modes): "
                                           f"max |error| {_g(self.max_abs_error)} (relative {_g(self.max_rel_error)})",
                          [self.diagnostic])


def _loop_dict(loop):
    if loop is None:
        return None
    weak = loop.least_damped_residual
    lam = loop.eigenvalues[loop.eigenvalues.imag >= 0]
    return {"stable": loop.stable, "marginal": loop.marginal, "max_real_part": loop.max_real_part,
            "eigenvalues": [{"alpha": float(-z.real), "beta": float(abs(z.imag))} for z in sorted(lam, key=abs)],
            "least_damped_residual": ({"mode": weak[0], "alpha": weak[1], "beta": weak[2]} if weak else None)}


@dataclass(frozen=True, eq=False, kw_only=True)
class ManeuverCase:
    """A finite-horizon maneuver to rest at t_f (§4.2) and its checks."""

    name: str
    horizon: float
    method: str
    solution: object                      # maneuver.ManeuverSolution (None when infeasible)
    exact: object | None                  # the exact solution (reference for the checks)
    outputs: tuple[str, ...]
    output_rows: np.ndarray
    actuators: tuple[str, ...]
    peak_forces: np.ndarray | None = None
    max_abs_outputs: np.ndarray | None = None
    cost: float | None = None
    agreement: dict = field(default_factory=dict)
    feasible: bool = True
    shortest_horizon: float | None = None
    sweep: dict | None = None
    diagnostics: tuple[str, ...] = ()
    problem: ctl.ModalProblem | None = None       # the modal problem solved

    @property
    def diagnostic(self) -> str | None:
        return "; ".join(self.diagnostics) or None

    def closed_form(self) -> dict | None:
        """Coefficients of the outputs and forces in the basis of (4.17) (exact method only)."""
        if self.exact is None or self.method != "exact":
            return None
        from .errors import SolverError
        from .maneuver import closed_form_basis
        try:
            labels, coef, resid = closed_form_basis(self.exact, self.problem, self.output_rows)
        except (SolverError, np.linalg.LinAlgError, ValueError):      # a horizon the basis cannot span
            return None
        names = list(self.outputs) + list(self.actuators)
        return {"basis": labels, "coefficients": {n: c for n, c in zip(names, coef)}, "fit_residual": resid}

    def to_dict(self) -> dict:
        """Plain data, as ``maneuver --json`` prints it."""
        return plain({
            "case": self.name, "horizon": self.horizon, "method": self.method, "feasible": self.feasible,
            "peak_forces": dict(zip(self.actuators, self.peak_forces)) if self.peak_forces is not None else None,
            "cost": self.cost,
            "max_abs_outputs": (dict(zip(self.outputs, self.max_abs_outputs))
                                if self.max_abs_outputs is not None else None),
            "agreement": self.agreement or None, "shortest_horizon": self.shortest_horizon,
            "exact_route": self.exact.info.get("route") if self.exact is not None else None,
            "closed_form": self.closed_form(),
            "sweep": self.sweep, "diagnostic": self.diagnostic})

    def to_frame(self):
        """Time histories on the solution's grid: t [s], forces [N], outputs."""
        sol = self.solution
        if sol is None:
            return _frame([])
        t = np.linspace(0.0, self.horizon, 401)
        x, f = sol.evaluate(t) if sol.evaluate is not None else (sol.states, sol.forces)
        t = t if sol.evaluate is not None else sol.times
        data = {"t": t}
        data.update({f"{a} [N]": f[:, j] for j, a in enumerate(self.actuators)})
        if len(self.outputs):
            y = x @ self.output_rows.T
            data.update({o: y[:, j] for j, o in enumerate(self.outputs)})
        return _frame(data)

    def _repr_html_(self) -> str:
        from .notebook import frame_html
        status = "" if self.feasible else ": INFEASIBLE"
        return frame_html(self.to_frame(), f"{self.method} maneuver of {self.name} to rest at t_f = {self.horizon:g} s"
                                           f"{status}", [self.diagnostic])

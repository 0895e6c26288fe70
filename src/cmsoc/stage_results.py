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


@dataclass(frozen=True, eq=False, kw_only=True)
class ControlCase:
    """Everything the control stage reports for one case (§3.3).

    A set without a solution (dependent actuators, no stabilising control) has ``law = None``
    and its reasons in ``diagnostics``; the arrays of a solution are then None.

    Attributes
    ----------
    name : str
        The case's name.
    structural : StructuralResult
        The structural stage of the case's actuator set.
    problem : ModalProblem or None
        The weights, damping and B̂ solved (:func:`cmsoc.modal_problem`); None when not formed.
    law : ControlLaw or None
        The control law: its gains [g_d g_v] (n_a × 2n_m), modal gains, closed loop and route.
    x0 : (2 n_m,) ndarray
        The initial state (η(0), η̇(0)) (:func:`cmsoc.initial_state`).
    poles : tuple of Pole
        Per controlled mode, its closed-loop pole −α ± iβ [1/s] (3 % settling time 3.5/α [s]).
    peak_forces : (n_a,) ndarray or None
        max_{t ≥ 0} |F_a(t)| of each actuator [N], from the closed-form trajectory.
    peak_times : (n_a,) ndarray or None
        When each peak force occurs [s].
    peak_strokes : (n_a,) ndarray or None
        Peak elongation b_jᵀq of each actuator [m] (:func:`cmsoc.cases.stroke_rows`).
    cost : float or None
        J of (3.7) from ``x0``.
    dof_gains : tuple of (ndarray, ndarray) or None
        G_d, G_v (3.22), each n_a × n_dof: F_a = −(G_d q + G_v q̇); None for a model without DOFs.
    dof_labels : tuple of str or None
        The columns of G_d, G_v (``"27.ux"``).
    sensor_gains : (n_a, n_s) ndarray or None
        G of (A.7), F_a = −G y for the case's sensor readings y; None without sensors or when they
        do not observe the modal state.
    observability_rank : int or None
        The rank of C̃ (A.1) of the case's sensors (None without sensors).
    observability_condition : float or None
        σ_max/σ_min of C̃ (None when rank-deficient).
    route_agreement : float or None
        The largest relative difference of the closed-loop poles of route (a) ``"operator"`` and
        route (b) ``"riccati"`` (None without the cross-check).
    outputs : tuple of str
        The case's output DOFs.
    output_rows : (n_out, 2 n_m) ndarray or None
        Their rows over x = (η, η̇): q = Φη at each output.
    diagnostics : tuple of str
        What the stage noticed, in words (joined: :attr:`diagnostic`).
    closed_loop_flow : Flow or None
        The closed-loop flow from ``x0`` the stage already decomposed (:attr:`flow` uses it).
    """

    name: str
    structural: StructuralResult
    problem: ctl.ModalProblem | None = None
    law: ctl.ControlLaw | None = None
    x0: np.ndarray
    poles: tuple[ctl.Pole, ...] = ()
    peak_forces: np.ndarray | None = None
    peak_times: np.ndarray | None = None
    peak_strokes: np.ndarray | None = None
    cost: float | None = None
    dof_gains: tuple[np.ndarray, np.ndarray] | None = None
    dof_labels: tuple[str, ...] | None = None
    sensor_gains: np.ndarray | None = None
    observability_rank: int | None = None
    observability_condition: float | None = None
    route_agreement: float | None = None
    outputs: tuple[str, ...] = ()
    output_rows: np.ndarray | None = None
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

    closed_loop_flow: ctl.Flow | None = None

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
    """The verification stage of one case: the control forces on the n_v-mode or full model.

    Attributes
    ----------
    name : str
        The case's name.
    method : str
        ``"modal"`` or ``"newmark"``.
    n_modes_model : int
        The modes of the verification model: n_v (``modal``), every mode of the model (``newmark``).
    outputs : tuple of str
        The output DOFs compared.
    times : (n_t,) ndarray
        The sample times [s].
    control_response : (n_t, n_out) ndarray
        The control stage's displacements at the outputs, q = Φ_nm η [m, rad].
    response : (n_t, n_out) ndarray
        The verification model's displacements under the control forces [m, rad].
    passive_response : (n_t, n_out) ndarray or None
        The same initial state without control (Figure 5-11's thin line).
    max_abs_error : float or None
        max |response − control_response| over the times and outputs [m, rad].
    max_rel_error : float or None
        ``max_abs_error`` over the largest |control_response| (None when that is 0).
    residual_modes : tuple of (int, float, float)
        (mode, f [Hz], free-vibration amplitude √(η² + (η̇/ω)²) at t_end) of each residual mode
        n_m+1 … n_v: the spillover left in them.
    closed_loop : ClosedLoop or None
        The control law closed on the n_v-mode model (:func:`cmsoc.verify.spillover`): its
        eigenvalues and stability.
    closed_loop_full : ClosedLoop or None
        The same on the full model (small models with sensors).
    control : ControlCase or None
        The control stage of the case.
    diagnostics : tuple of str
        What the stage noticed, in words.
    """

    name: str
    method: str
    n_modes_model: int
    outputs: tuple[str, ...]
    times: np.ndarray
    control_response: np.ndarray
    response: np.ndarray
    passive_response: np.ndarray | None = None
    max_abs_error: float | None = None
    max_rel_error: float | None = None
    residual_modes: tuple[tuple[int, float, float], ...] = ()
    closed_loop: object | None = None
    closed_loop_full: object | None = None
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
    """A finite-horizon maneuver to rest at t_f (§4.2) and its checks.

    Attributes
    ----------
    name : str
        The case's name.
    horizon : float
        t_f [s].
    method : str
        ``"exact"``, ``"collocation"`` or ``"qp"``.
    solution : ManeuverSolution or None
        The maneuver by ``method``; None when infeasible or not computed.
    exact : ManeuverSolution or None
        The exact solution, the reference of the checks (None when it failed).
    outputs : tuple of str
        The case's output DOFs.
    output_rows : (n_out, 2 n_m) ndarray
        Their rows over x = (η, η̇).
    actuators : tuple of str
        The case's actuators.
    peak_forces : (n_a,) ndarray or None
        max_t |F_a(t)| of each actuator over [0, t_f] [N].
    max_abs_outputs : (n_out,) ndarray or None
        max_t |q(t)| at each output.
    cost : float or None
        J of (3.7) over [0, t_f].
    agreement : dict
        The cross-checks by the method checked against (``"collocation"``, ``"exact"``): relative
        differences of the peak forces and the cost.
    feasible : bool
        False when the QP finds no maneuver within the limits, or the maneuver could not be computed.
    shortest_horizon : float or None
        The shortest feasible t_f for the limits [s] (``qp`` with limits only).
    sweep : dict or None
        Peak force and outputs of the exact maneuver for t_f from horizon/2 to 2·horizon
        (:func:`cmsoc.maneuver.horizon_sweep`; with ``sweep=True``).
    diagnostics : tuple of str
        What the stage noticed, in words.
    problem : ModalProblem or None
        The modal problem solved.
    """

    name: str
    horizon: float
    method: str
    solution: object
    exact: object | None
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
    problem: ctl.ModalProblem | None = None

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

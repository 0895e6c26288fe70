"""State-space export of a controlled case: A, B, C, D of the open and the closed loop, for
other tools (python-control, MATLAB, Simulink, a controller's code generator).

Modal coordinates (every model), the n_m controlled modes:

* state x = (η, η̇), 2 n_m;  input F_a, the actuator forces [N];
* open loop   ẋ = A x + B F_a,  A = [[0, I], [−Ω², −Δ]],  B = [[0], [B̂]];
* closed loop F_a = −K x + r (K = [g_d g_v] of (A.2), r an added force [N]):
  ẋ = (A − B K) x + B r;
* outputs y = (q at the case's output DOFs [m or rad], F_a [N]):
  open loop C = [[C_q Φ, 0], [0]], D = [[0], [I]]; closed loop C = [[C_q Φ, 0], [−K]], D = [[0], [I]].

DOF coordinates (finite-element models, n_dof ≤ ``DOF_LIMIT``): state (q, q̇) over the
independent DOFs, M q̈ + C q̇ + K q = B F_a:

* A = [[0, I], [−M⁻¹K, −M⁻¹C]], B = [[0], [M⁻¹B]];
* closed loop F_a = −G_d q − G_v q̇ + r (3.22), outputs (q at the output DOFs, F_a).

C is the model's damping matrix (or the case's Rayleigh damping); with a modal
``damping_ratio`` there is no damping matrix, so C = MΦΔΦᵀM on the controlled modes (the other
modes undamped) — stated in ``notes``.  The controlled poles are eigenvalues of the DOF closed loop
too: the gains see only the controlled modes (η = ΦᵀMq), so the residual modes keep their open-loop
poles (control spillover moves no pole).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

DOF_LIMIT = 2000            # DOF-coordinate matrices are dense: small models only
# The dense arrays of the DOF systems, in n_dof² float64 each: M, K, C (3), M⁻¹K and M⁻¹C (2), A of the
# open and of the closed loop, order 2·n_dof (4 + 4): 13·n_dof²·8 bytes (0.4 GiB at DOF_LIMIT; the 5,982
# DOFs the fuzz asked for, 3.5 GiB, ended in a MemoryError).
DOF_ARRAYS = 13


@dataclass(frozen=True, eq=False)
class StateSpace:
    """ẋ = A x + B u, y = C x + D u, with names for the states, inputs and outputs.

    Attributes
    ----------
    A : (n, n) array
        State matrix.
    B : (n, m) array
        Input matrix.
    C : (p, n) array
        Output matrix.
    D : (p, m) array
        Feed-through.
    states, inputs, outputs : tuple of str
        The names of the n states, m inputs and p outputs (cmsoc's: DOF names keep their dot,
        :meth:`control_names` gives python-control's).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    @property
    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)

    def to_dict(self) -> dict:
        from .jsonout import plain
        return plain({"A": self.A, "B": self.B, "C": self.C, "D": self.D, "states": list(self.states),
                      "inputs": list(self.inputs), "outputs": list(self.outputs)})

    def to_control(self):
        """The system as a python-control ``StateSpace`` (``pip install control``), with the state,
        input and output names: margins, Bode plots, ``c2d`` and the rest of python-control apply.

        python-control keeps the dot for ``subsystem.signal`` and refuses it in a signal's name, so a
        DOF name ``"27.ux"`` becomes ``"27_ux"`` there (:meth:`control_names` gives the mapping)."""
        try:
            import control
        except ImportError:
            from .errors import InputError
            raise InputError("to_control", "needs python-control: pip install control") from None
        names = {key: list(self.control_names(key).values()) for key in ("states", "inputs", "outputs")}
        return control.ss(self.A, self.B, self.C, self.D, **names)

    def control_names(self, which: str = "outputs") -> dict[str, str]:
        """cmsoc's name -> the name in :meth:`to_control` for ``which`` ("states", "inputs", "outputs"):
        dots replaced by underscores, made unique with a numeric suffix where that collides."""
        out, seen = {}, set()
        for name in getattr(self, which):
            new = base = str(name).replace(".", "_")
            k = 1
            while new in seen:
                k += 1
                new = f"{base}_{k}"
            seen.add(new)
            out[name] = new
        return out

    def _repr_html_(self) -> str:
        n, m, p = self.A.shape[0], self.B.shape[1], self.C.shape[0]
        poles = np.sort_complex(self.poles)
        slowest = f"{max(poles.real):.4g}" if len(poles) else "–"
        return (f"<table><tr><th>states</th><th>inputs</th><th>outputs</th><th>largest Re(pole) [1/s]</th></tr>"
                f"<tr><td>{n}</td><td>{m}: {', '.join(self.inputs)}</td><td>{p}: {', '.join(self.outputs)}</td>"
                f"<td>{slowest}</td></tr></table>")


@dataclass(frozen=True, eq=False)
class CaseStateSpace:
    """The four systems of one controlled case (DOF ones None where not formed)."""

    name: str
    modal_open: StateSpace
    modal_closed: StateSpace
    dof_open: StateSpace | None = None
    dof_closed: StateSpace | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict:
        return {"name": self.name,
                "modal": {"open_loop": self.modal_open.to_dict(), "closed_loop": self.modal_closed.to_dict()},
                "dof": (None if self.dof_open is None else
                        {"open_loop": self.dof_open.to_dict(), "closed_loop": self.dof_closed.to_dict()}),
                "notes": list(self.notes)}


LOOPS = ("closed", "open")
COORDINATES = ("modal", "dof")


def state_space(study, case, loop: str = "closed", coordinates: str = "modal") -> StateSpace:
    """One state-space system of a controlled case, for python-control and other tools.

    Parameters
    ----------
    study : Study
    case : Case or str
        The case (its actuators, modes, weights) or its name.
    loop : {"closed", "open"}
        ẋ = (A − BK)x + Br with F_a = −Kx + r, or ẋ = Ax + BF_a (the module docstring).
    coordinates : {"modal", "dof"}
        x = (η, η̇) over the n_m controlled modes, or (q, q̇) over the independent DOFs
        (finite-element models up to ``DOF_LIMIT`` DOFs; DOFs without mass condensed statically).

    Returns
    -------
    StateSpace
        ``A, B, C, D`` with names; ``to_control()`` gives a python-control ``StateSpace`` whose poles
        are the control stage's (closed loop).

    Raises
    ------
    InputError
        ``study`` not a study, ``case`` neither one of its cases nor a case name, an unknown ``loop`` or
        ``coordinates``, a case without a control law, or DOF coordinates the model cannot have (no DOFs,
        more than ``DOF_LIMIT`` of them: refused before anything is allocated).
    """
    from .errors import InputError
    if not isinstance(loop, str) or loop not in LOOPS:
        raise InputError("loop", f"must be one of {', '.join(LOOPS)}, got {_shown(loop)}")
    if not isinstance(coordinates, str) or coordinates not in COORDINATES:
        raise InputError("coordinates", f"must be one of {', '.join(COORDINATES)}, got {_shown(coordinates)}")
    css = case_state_space(study, case, dof=coordinates == "dof", dof_field="coordinates")
    if coordinates == "modal":
        return css.modal_closed if loop == "closed" else css.modal_open
    return css.dof_closed if loop == "closed" else css.dof_open


def case_state_space(study, case, control=None, dof: bool | None = None,
                     dof_field: str = "dof") -> CaseStateSpace:
    """The state-space systems of ``case`` (a :class:`~cmsoc.config.Case` of ``study`` or its name)
    through the control stage (``control``: its :class:`~cmsoc.stage_results.ControlCase`, computed when not
    given).

    Parameters
    ----------
    study : Study
    case : Case or str
        One of ``study``'s cases, or its name.
    control : ControlCase, optional
        The case's control stage, when already computed.
    dof : bool, optional
        Also in DOF coordinates (default: for finite-element models with at most ``DOF_LIMIT``
        independent DOFs); ``dof=True`` beyond is refused before the control stage runs or anything is
        allocated.
    dof_field : str
        The argument an error about the DOF coordinates names (``state_space`` passes ``"coordinates"``).

    Returns
    -------
    CaseStateSpace

    Raises
    ------
    InputError
        ``study`` is not a :class:`~cmsoc.config.Study`; ``case`` is not one of its cases (None, a number,
        an unknown name, a case of another study); no control law; DOF coordinates refused."""
    from .cases import control_case, damping, output_matrix
    from .errors import InputError

    case = _study_case(study, case)
    model = study.model
    if dof and model.has_dofs and model.n_dof > DOF_LIMIT:
        from .tolerances import gib
        n = model.n_dof
        raise InputError(dof_field, f"DOF coordinates of the model's {n:,} DOFs are dense matrices of about "
                                    f"{gib(DOF_ARRAYS * 8.0 * n * n)} (A of order {2 * n:,}), above the limit "
                                    f"of {DOF_LIMIT:,} DOFs: use the modal coordinates", file=study.name)
    cc = control if control is not None else control_case(study, case, cross_check=False)
    if cc.law is None:
        raise InputError(f"cases.{case.name}", f"no control law to export: {cc.diagnostic or 'not solved'}",
                         file=study.name)
    p, law = cc.problem, cc.law
    n, n_a = p.n_modes, p.n_actuators
    acts = tuple(cc.structural.actuators)
    names, rows = output_matrix(study, case)
    states = tuple(f"eta{i + 1}" for i in range(n)) + tuple(f"eta{i + 1}_dot" for i in range(n))
    outs = tuple(names) + tuple(f"F_{a}" for a in acts)
    A = p.state_matrix
    B = np.vstack([np.zeros((n, n_a)), p.B_hat])
    K = law.gains
    Cq = np.asarray(rows, float).reshape(len(names), 2 * n)
    D = np.vstack([np.zeros((len(names), n_a)), np.eye(n_a)])
    modal_open = StateSpace(A, B, np.vstack([Cq, np.zeros((n_a, 2 * n))]), D, states, acts, outs)
    modal_closed = StateSpace(law.closed_loop, B, np.vstack([Cq, -K]), D, states, acts, outs)
    notes: list[str] = []
    use_dof = dof if dof is not None else (model.has_dofs and model.n_dof <= DOF_LIMIT)
    if not use_dof:
        return CaseStateSpace(case.name, modal_open, modal_closed, notes=tuple(notes))
    if not model.has_dofs or cc.dof_gains is None:
        raise InputError("dof", f"an {model.kind} model has no DOF space", file=study.name)
    M = _dense(model.mass)
    Kst = _dense(model.stiffness)
    damp = damping(study, case, n)
    if damp.matrix is not None:
        Cd = _dense(damp.matrix)
    elif np.any(damp.delta):
        from .analysis import analysis

        phi = analysis(study).modes_upto(n).shapes[:, :n]
        MP = M @ phi
        Cd = MP @ damp.delta @ MP.T
        notes.append("modal damping_ratio: C = MΦΔΦᵀM on the controlled modes, the other modes undamped")
    else:
        Cd = np.zeros_like(M)
    Bf = model.input_matrix(study.actuator_list(case.actuators))
    Cq_all = np.array([model.dof_vector(o, o) for o in names]).reshape(len(names), M.shape[0])
    Gd, Gv = cc.dof_gains
    cond = _condensed(model, M, Kst, Cd, Bf, Cq_all, Gd, Gv, study.name)
    if cond.notes:
        notes += list(cond.notes)
    nd = cond.M.shape[0]
    Minv_K = np.linalg.solve(cond.M, cond.K)
    Minv_C = np.linalg.solve(cond.M, cond.C)
    Minv_B = np.linalg.solve(cond.M, cond.B)
    Ad = np.block([[np.zeros((nd, nd)), np.eye(nd)], [-Minv_K, -Minv_C]])
    Bd = np.vstack([np.zeros((nd, n_a)), Minv_B])
    Cqd = np.hstack([cond.Cq, np.zeros((len(names), nd))])
    Dd = np.vstack([cond.Dq, np.eye(n_a)])
    G = np.hstack([cond.Gd, cond.Gv])
    dstates = cond.labels + tuple(f"{lab}_dot" for lab in cond.labels)
    dof_open = StateSpace(Ad, Bd, np.vstack([Cqd, np.zeros((n_a, 2 * nd))]), Dd, dstates, acts, outs)
    # closed loop F_a = −G x + r: the outputs' feed-through D_q r adds −D_q G x
    Cq_closed = Cqd - cond.Dq @ G
    dof_closed = StateSpace(Ad - Bd @ G, Bd, np.vstack([Cq_closed, -G]), Dd, dstates, acts, outs)
    return CaseStateSpace(case.name, modal_open, modal_closed, dof_open, dof_closed, tuple(notes))


def _shown(value) -> str:
    """A value of the wrong kind for a message: its repr, cut, and its type."""
    text = repr(value)
    text = text if len(text) <= 60 else text[:57] + "..."
    return f"{text} ({type(value).__name__})"


def _study_case(study, case):
    """``case`` as one of ``study``'s cases: the case itself (the same object, or an equal one), or the
    case of that name.  Anything else is an InputError naming the argument: a study that is not one,
    None, a number, an unknown name, a case of another study."""
    from .settings import Study
    from .errors import InputError

    if not isinstance(study, Study):
        raise InputError("study", f"must be a study (cmsoc.load_study(path)), got {_shown(study)}")
    if isinstance(case, str):
        try:
            return study.case(case)
        except InputError as err:
            raise InputError("case", err.message, file=study.name) from None
    names = ", ".join(c.name for c in study.cases) or "none"
    if not hasattr(case, "name") or not hasattr(case, "actuators") or not hasattr(case, "modes"):
        raise InputError("case", f"must be a case of the study or its name (cases: {names}), got {_shown(case)}",
                         file=study.name)
    for own in study.cases:
        if own is case:
            return own
    for own in study.cases:
        try:
            same = bool(own == case)
        except (TypeError, ValueError):          # fields that do not compare as a whole
            same = False
        if same:
            return own
    raise InputError("case", f"case {str(case.name)[:60]!r} is not a case of this study (another study's, or a "
                             f"changed copy; cases: {names}): give the case of this study or its name",
                     file=study.name)


@dataclass(frozen=True, eq=False)
class _DofSystem:
    """The second-order system M q̈ + C q̇ + K q = B F_a, y = C_q q + D_q F_a, F_a = −G_d q − G_v q̇
    over the DOFs that carry mass (all of them when every DOF has mass)."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    B: np.ndarray
    Cq: np.ndarray
    Dq: np.ndarray
    Gd: np.ndarray
    Gv: np.ndarray
    labels: tuple
    notes: tuple = ()


def _condensed(model, M, K, C, B, Cq, Gd, Gv, file) -> _DofSystem:
    """The DOF system, with the DOFs without mass (s) condensed statically onto those with mass (m)
    (:class:`cmsoc.modal.Condensation`).

    A massless DOF carries no inertia, so K_ss q_s + K_sm q_m = f_s holds at every instant:
    q_s = −X q_m + K_ss⁻¹ B_s F_a, X = K_ss⁻¹ K_sm.  Substituted into the rows of m,

        M_mm q̈_m + C_mm q̇_m + (K_mm − K_ms X) q_m = (B_m − Xᵀ B_s) F_a,

    and an output y = c_m q_m + c_s q_s = (c_m − c_s X) q_m + c_s K_ss⁻¹ B_s F_a has a feed-through
    (the static deflection of the massless DOFs under the forces).  This is exact when the damping does
    not act on the massless DOFs (C_sm = C_ss = 0: modal damping C = MΦΔΦᵀM, or none; stiffness-
    proportional damping there would make q_s first-order states) and when the gains do not feed back
    q_s (G = Kη ΦᵀM: zero on DOFs without mass) — else InputError.
    """
    from .errors import InputError
    from .modal import Condensation

    labels = tuple(model.dof_labels)
    if not len(getattr(model, "massless", ())):
        return _DofSystem(M, C, K, B, Cq, np.zeros((len(Cq), B.shape[1])), Gd, Gv, labels)
    cond = Condensation(model)
    s, m, X = cond.s, cond.m, cond.X
    scale = lambda a: max(float(np.abs(a).max()), 1e-300)
    if np.abs(C[s]).max(initial=0.0) > 1e-12 * scale(C) or np.abs(C[:, s]).max(initial=0.0) > 1e-12 * scale(C):
        raise InputError("dof", f"{len(s)} DOFs carry no mass and the damping acts on them (stiffness-proportional "
                                "damping?): their DOF coordinates would be first-order states; use the modal "
                                "coordinates", file=file)
    for G in (Gd, Gv):
        if np.abs(G[:, s]).max(initial=0.0) > 1e-12 * scale(G):
            raise InputError("dof", "the gains feed back DOFs without mass; use the modal coordinates", file=file)
    return _DofSystem(cond.M, C[np.ix_(m, m)], cond.K, B[m] - X.T @ B[s], Cq[:, m] - Cq[:, s] @ X,
                      Cq[:, s] @ cond.static(B[s]), Gd[:, m], Gv[:, m], tuple(labels[i] for i in m),
                      (f"{len(s)} DOFs without mass condensed statically: the DOF states are those of the "
                       f"{len(m)} DOFs that carry mass; outputs at massless DOFs have a feed-through",))


def _dense(a) -> np.ndarray:
    return a.toarray() if hasattr(a, "toarray") else np.asarray(a, float)

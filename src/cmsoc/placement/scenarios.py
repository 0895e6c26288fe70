"""Robust placement's perturbed models (``[[scenarios]]``): each scenario's model, its modes matched to the
nominal modes, and the candidates' participation in it.

A scenario multiplies named properties of the study's model by factors
(:class:`~cmsoc.settings.Scenario`; the model is rebuilt by
:func:`cmsoc.model.build.scaled_model`).  Its modes are computed with the
study's modal settings (the sign DOFs) and matched to the nominal modes
1..n_m by the mass-weighted MAC (:func:`cmsoc.mac.match_modes`): the
scenario's column i is the mode that *is* nominal mode i in the perturbed
model, whatever its place in the scenario's spectrum, with its sign aligned to
the nominal shape.  The participation of the search's candidates in a
scenario, b̃_c = Ψ̃ᵀ b_c with Ψ̃ the matched modes, then has its columns in the
nominal order, row for row the same candidates as the nominal search's, so a
set's κ (score) in every scenario is that of the same physical modes.

Two refusals keep the worst case meaningful.  A nominal mode whose match has a
MAC below :data:`~cmsoc.mac.MAC_MIN` has no counterpart in the scenario, and
"its κ in the same modes" would compare different deformations: an
:class:`~cmsoc.errors.InputError` names the scenario and the mode (a note
would let a search report a worst case of a quantity that changed meaning).
And the search's merged classes (``merge_equivalent``), decided on the nominal
model, must hold in every scenario (:data:`EQUIVALENCE_RTOL`), else
``search.merge_equivalent`` is refused by name (mirror images are not skipped
in the worst case, so ``symmetry`` needs no such check).

This module is study-level glue (it reads settings and the study); the
numerics of the matching are :mod:`cmsoc.mac`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..analysis import analysis
from ..errors import InputError
from ..mac import MAC_MIN, ModeMatch, match_modes, matching_window
from ..modal import Modes, modal_analysis
from ..model.base import StructureModel
from ..settings import Scenario, Study

__all__ = ["ScenarioModes", "scenario_model", "scenario_modes", "scenario_participations", "matching_window",
           "MAC_MIN", "SCENARIO_DENSE_LIMIT", "EQUIVALENCE_RTOL"]

# DOFs up to which a scenario's modes are solved densely (every mode, as the nominal model's small models are);
# above it shift-invert Lanczos solves only the 2·n_m + 2 modes the matching looks at.  On the mast (1,086
# DOFs, 14 modes) Lanczos took 0.6 s against 2-19 s for the dense solve on 2 shared cores, with ω within
# 1e-13 and the shapes within 3e-11 of the dense ones (relative); the frame (114 DOFs) stays dense.
SCENARIO_DENSE_LIMIT = 300
# Two candidates the nominal search merged (merge_equivalent: rows equal up to sign) must stay alike in every
# scenario to this relative tolerance of the largest participation: symmetric rounding is ~1e-13, a scenario
# that changes one side of a structure by 1 % moves them apart by ~1e-2.
EQUIVALENCE_RTOL = 1e-6


@dataclass(frozen=True, eq=False)
class ScenarioModes:
    """One scenario's view of the search's candidates, columns in the nominal modes' order.

    Attributes
    ----------
    name : str
        The scenario's name.
    participation : ndarray, (n_cand, n_m)
        Row c is candidate c's participation in the scenario's matched modes (the same candidates, in
        the same order, as the nominal search's :class:`~cmsoc.placement.candidates.Candidates`).
    mac : ndarray, (n_m,)
        The mass-weighted MAC of nominal mode i with its match (1: the same shape).
    omega : ndarray, (n_m,)
        The matched modes' ω [rad/s], in the nominal order (not necessarily ascending).
    order : ndarray, (n_m,)
        The scenario's mode (0-based, in its own ascending order) matched to nominal mode i.
    """

    name: str
    participation: np.ndarray
    mac: np.ndarray
    omega: np.ndarray
    order: np.ndarray

    def to_dict(self) -> dict:
        """The JSON form: name, the MAC and ω of each matched mode (nominal order), the scenario's mode number
        (1-based) matched to each."""
        return {"name": self.name, "mac": [float(x) for x in self.mac], "omega": [float(x) for x in self.omega],
                "modes": [int(j) + 1 for j in self.order]}

    @property
    def swapped(self) -> bool:
        """Whether the matching reordered the scenario's modes."""
        return bool(np.any(self.order != np.arange(len(self.order))))


def scenario_model(study: Study, scenario: Scenario) -> StructureModel:
    """The study's model with ``scenario``'s properties scaled (built once per study and scenario).

    Raises
    ------
    InputError
        Naming the study's file and ``scenarios[i].scale."<key>"``: a key the model does not have, or a
        scaled model the builder refuses.
    """
    return analysis(study).scenario_model(scenario)


def scenario_modes(study: Study, scenario: Scenario, n_m: int) -> tuple[Modes, ModeMatch | None]:
    """The scenario's modes matched to the study's first ``n_m`` modes, in the nominal order.

    The scenario's model is solved with the study's modal settings (its sign DOFs) for the first
    :func:`~cmsoc.mac.matching_window` modes; nominal mode i is matched to one of them by the
    mass-weighted MAC (:func:`cmsoc.mac.match_modes`, the nominal mass matrix), the sign made to agree
    with the nominal shape.  An ss_beam scenario scales EI or the mass per length uniformly, which leaves
    every shape sin(iπx/L) and the order of the modes: its match is the identity with MAC 1 (returned as
    None).

    Returns
    -------
    modes : Modes
        ``n_m`` modes: column i (ω_i, shape i) is the scenario's counterpart of nominal mode i.
    match : ModeMatch or None
        The matching (order, signs, MAC values, the window's MAC matrix).

    Raises
    ------
    InputError
        Naming ``scenarios[i]``: a nominal mode whose best match has a MAC below
        :data:`~cmsoc.mac.MAC_MIN` (the scenario changes that mode's shape too much for "its κ in the same
        modes" to mean anything), or a scenario model the modal analysis refuses.
    """
    return analysis(study).remember(("modes", scenario.name, tuple(scenario.scale.items()), n_m),
                                    lambda: _matched_modes(study, scenario, n_m))


def _matched_modes(study: Study, scenario: Scenario, n_m: int) -> tuple[Modes, ModeMatch | None]:
    """scenario_modes, computed (its docstring)."""
    model = scenario_model(study, scenario)
    cap = study.model.max_modes
    if cap is not None and n_m > cap:
        raise InputError("search.modes", f"{n_m} modes requested, the model has {cap}", file=study.name)
    nominal = analysis(study).modes_upto(n_m)
    window = matching_window(n_m, cap if cap is not None else 2 * n_m + 2)
    try:
        big = model.n_dof is not None and model.n_dof > SCENARIO_DENSE_LIMIT and window < model.max_modes - 1
        solver = "lanczos" if big else "auto"
        own = modal_analysis(model, window, study.sign_dofs, solver=solver, field=f"{scenario.field}.scale")
    except InputError as err:
        raise InputError(f"{scenario.field}.scale", f"scenario {scenario.name!r}: {err.message}",
                         file=study.name) from None
    if nominal.shapes is None:                      # ss_beam: uniform scaling keeps the shapes and their order
        return own.head(n_m), None
    match = match_modes(nominal.shapes[:, :n_m], own.shapes, study.model.mass, own.omega,
                        nominal.repeated_groups(n_m))
    i = match.worst()
    if match.mac[i] < MAC_MIN:
        j = int(match.order[i])
        best = int(np.argmax(match.matrix[i]))
        also = "" if best == j else f" (mode {best + 1}, MAC {match.matrix[i, best]:.2f}, matches another)"
        raise InputError(scenario.field, f"scenario {scenario.name!r}: nominal mode {i + 1} (ω = "
                                         f"{nominal.omega[i]:.4g} rad/s) has no counterpart: its match, mode "
                                         f"{j + 1} (ω = {own.omega[j]:.4g} rad/s), has MAC {match.mac[i]:.2f} < "
                                         f"{MAC_MIN}{also}; the scaling changes the mode's shape: use smaller "
                                         "factors or fewer modes", file=study.name)
    res = None if own.residuals is None else own.residuals[match.order]
    modes = Modes(omega=own.omega[match.order], shapes=match.shapes, n_rigid=min(own.n_rigid, n_m),
                  solver=own.solver, residual=own.residual if res is None else float(res.max()),
                  orthogonality=own.orthogonality, residuals=res,
                  route=tuple(own.route[j] for j in match.order) if own.route else (),
                  n_condensed=own.n_condensed)
    return modes, match


def scenario_participations(study: Study, n_m: int, candidates=None) -> tuple[ScenarioModes, ...]:
    """The candidates' participation in every scenario's matched modes, one :class:`ScenarioModes` each.

    Parameters
    ----------
    study : Study
        With ``[search]`` and ``[[scenarios]]``.
    n_m : int
        The group's number of modes.
    candidates : Candidates, optional
        The nominal search's candidates (:func:`cmsoc.placement.candidates.build_candidates`, after
        ``exclude``): the rows of every participation are these candidates in this order.  Without it
        they are built as the search builds them (the study's modes, ``search.candidates`` and its
        options, ``search.exclude`` dropped).

    Returns
    -------
    tuple of ScenarioModes
        In the order of ``study.scenarios``; ``participation`` is (n_cand, n_m), row c = candidate c's
        Ψ̃ᵀ b_c over the matched modes Ψ̃, with the columns of the rigid modes no candidate moves zero as in
        the nominal candidates.
    """
    if candidates is None:
        c, keep = _nominal_candidates(study, n_m)
    else:
        c, keep = candidates, None
    acts, unseen = list(c.actuators), list(c.unseen_rigid)
    out = []
    for sc in study.scenarios:
        modes, match = scenario_modes(study, sc, n_m)
        b = scenario_model(study, sc).modal_input_matrix(modes, acts, n_m).T
        b[:, unseen] = 0.0
        _check_equivalences(study, sc, n_m, c, b, modes)
        mac = np.ones(n_m) if match is None else match.mac
        order = np.arange(n_m) if match is None else match.order
        out.append(ScenarioModes(sc.name, b if keep is None else b[keep], mac, modes.omega[:n_m].copy(), order))
    return tuple(out)


def _nominal_candidates(study: Study, n_m: int):
    """The nominal search's candidates for ``n_m`` modes and the indices of those ``search.exclude`` leaves (a
    merged candidate goes with its class), as :func:`cmsoc.placement.search.run_search` forms them."""
    from .candidates import build_candidates

    cfg = study.search
    if cfg is None:
        raise InputError("search", "the configuration has no [search] section", file=study.name)
    try:
        c = build_candidates(study.model, analysis(study).modes_upto(n_m), cfg.candidates, study.actuators, n_m,
                             cfg.candidate_role)
    except InputError as err:
        raise err.with_file(study.name) from None
    drop = set(cfg.exclude)
    keep = [i for i, name in enumerate(c.names) if name not in drop and not drop & set((c.aliases or {}).get(name, ()))]
    return c, keep


def _check_equivalences(study: Study, scenario: Scenario, n_m: int, c, b: np.ndarray, modes: Modes) -> None:
    """Refuse a scenario that splits a merged class (``search.merge_equivalent``: candidates whose nominal rows
    are equal up to sign, of which the search keeps one).  Mirror images need no check: the worst-case search
    does not skip them (:mod:`cmsoc.placement.search`)."""
    if not c.aliases:
        return
    named = _unmerged(study, n_m)
    index = {name: i for i, name in enumerate(c.names)}
    pairs = [(r, a) for r, others in c.aliases.items() if r in index for a in others if a in named]
    if not pairs:
        return
    ba = scenario_model(study, scenario).modal_input_matrix(modes, [named[a] for _, a in pairs], n_m).T
    ba[:, list(c.unseen_rigid)] = 0.0
    br = b[[index[r] for r, _ in pairs]]
    err = np.minimum(np.abs(ba - br).max(axis=1), np.abs(ba + br).max(axis=1))
    scale = max(float(np.abs(b).max()), np.finfo(float).tiny)
    k = int(np.argmax(err))
    if err[k] > EQUIVALENCE_RTOL * scale:
        raise InputError("search.merge_equivalent", f"scenario {scenario.name!r} splits a merged class: "
                                                    f"{pairs[k][0]} and {pairs[k][1]} act alike on the nominal model "
                                                    f"but their participations differ by {err[k] / scale:.1e} of the "
                                                    "largest in the scenario; remove merge_equivalent when a "
                                                    "scenario changes one side of the structure", file=study.name)


def _unmerged(study: Study, n_m: int) -> dict:
    """Every candidate's actuator by name before merging (the merged classes' other members), built once."""
    from .candidates import CandidateOptions, build_candidates

    def build() -> dict:
        cfg = study.search
        opts = CandidateOptions(sections=cfg.sections, max_length=cfg.max_length, positions=cfg.positions)
        c = build_candidates(study.model, analysis(study).modes_upto(n_m), cfg.candidates, study.actuators, n_m, opts)
        return dict(zip(c.names, c.actuators))

    return analysis(study).remember(("unmerged", n_m), build)

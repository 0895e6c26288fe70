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

This module is study-level glue (it reads settings and the study); the
numerics of the matching are :mod:`cmsoc.mac`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .mac import MAC_MIN, ModeMatch, match_modes, matching_window
from .modal import Modes, modal_analysis
from .model.base import StructureModel
from .settings import Scenario, Study

__all__ = ["ScenarioModes", "scenario_model", "scenario_modes", "scenario_participations", "matching_window",
           "MAC_MIN"]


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
    from .model.build import scaled_model

    key = ("model", scenario.name, tuple(scenario.scale.items()))
    cache = study._scenario_cache
    if key not in cache:
        try:
            cache[key] = scaled_model(study.model, study.tables, study.path, scenario.scale, scenario.field)
        except InputError as err:
            raise err.with_file(study.name) from None
    return cache[key]

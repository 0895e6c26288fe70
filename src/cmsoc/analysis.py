"""The computed state of a study — its modes and its scenarios' models — kept apart from its settings.

A :class:`~cmsoc.settings.Study` is data only: the model, the actuators, the cases and the settings
as configured.  What the stages compute from it and share lives in its :class:`Analysis`:

* the modes, solved once for the largest count any stage has asked for (:meth:`Analysis.modes_upto`:
  a request for more solves again for the larger count and keeps that; the stages take the leading
  columns they need);
* what the robust search builds per scenario (the scaled model, its matched modes, the unmerged
  candidates), kept by :mod:`cmsoc.placement.scenarios` under keys naming everything they depend on.

:func:`analysis` gives the one Analysis of a study object (memoised by identity, released with the
study).  A study changed with :func:`dataclasses.replace` is another study, with an analysis of its
own — its model may differ.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING, Any, Callable

from .errors import InputError

if TYPE_CHECKING:
    from .modal import Modes

__all__ = ["Analysis", "analysis", "share_analysis"]


class Analysis:
    """The modes of ``study`` and its scenarios' computed objects, each computed once (module docstring).

    Parameters
    ----------
    study : Study
        The study; only what the modes depend on is kept (its model, ``mode_count``, ``sign_dofs``
        and the file name messages name), not the study itself.
    """

    def __init__(self, study):
        # what the modes depend on, not the study itself (the study owns its analysis, not the reverse)
        self.model, self.mode_count, self.sign_dofs, self.name = (study.model, study.mode_count, study.sign_dofs,
                                                                  study.name)
        self._modes: Modes | None = None
        self._memo: dict = {}

    @property
    def modes(self) -> Modes:
        """The study's first ``mode_count`` modes (computed once)."""
        return self.modes_upto(self.mode_count).head(self.mode_count)

    def modes_upto(self, count: int, field: str = "modes.count") -> Modes:
        """At least ``count`` modes (at most the model's), computed once and kept, so the stages
        share one solution; callers that need exactly ``count`` modes check ``.count``."""
        cap = self.model.max_modes
        count = min(count, cap) if cap is not None else count
        if self._modes is not None and self._modes.count >= count:
            return self._modes
        want = max(count, self.mode_count)
        self._modes = self.compute_modes(want if cap is None else min(want, cap), field)
        return self._modes

    def compute_modes(self, count: int, field: str = "modes.count") -> Modes:
        """Solve for exactly ``count`` modes (not kept); errors name the study's file."""
        from .modal import modal_analysis

        try:
            return modal_analysis(self.model, count, self.sign_dofs, field=field)
        except InputError as err:
            raise err.with_file(self.name) from None

    def scenario_model(self, scenario):
        """The model with ``scenario``'s properties scaled (a :class:`~cmsoc.settings.Scenario`; built once,
        by :func:`cmsoc.model.build.scaled_model`); errors name the study's file and the scenario's field."""
        def build():
            from .model.build import scaled_model

            try:
                return scaled_model(self.model, scenario.scale, scenario.field, scenario.parts())
            except InputError as err:
                raise err.with_file(self.name) from None

        return self.remember(("model", scenario.name, tuple(scenario.scale.items())), build)

    def remember(self, key: tuple, make: Callable[[], Any]) -> Any:
        """The object kept under ``key``, made by ``make()`` the first time (a key names everything
        the object depends on besides the study)."""
        if key not in self._memo:
            self._memo[key] = make()
        return self._memo[key]


_ANALYSES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def analysis(study) -> Analysis:
    """The one :class:`Analysis` of ``study`` (created on first use).

    Parameters
    ----------
    study : Study
        Looked up by identity; its analysis is released with it.

    Returns
    -------
    Analysis
    """
    an = _ANALYSES.get(study)
    if an is None:
        an = _ANALYSES[study] = Analysis(study)
    return an


def share_analysis(new, old):
    """Let ``new`` use ``old``'s analysis: its modes and scenario models are not computed again.

    Parameters
    ----------
    new : Study
        ``old`` with other settings (:func:`dataclasses.replace`): the same model, mode count and
        sign rule.
    old : Study
        The study whose analysis is shared.

    Returns
    -------
    Study
        ``new``.

    Raises
    ------
    ValueError
        When the two differ in what the analysis depends on.
    """
    if new.model is not old.model or new.mode_count != old.mode_count or new.sign_dofs != old.sign_dofs:
        raise ValueError("share_analysis: the studies differ in their model, mode count or sign DOFs")
    _ANALYSES[new] = analysis(old)
    return new

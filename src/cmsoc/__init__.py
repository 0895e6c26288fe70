"""cmsoc — constrained modal space optimal control (CMSOC) of structures.

A design tool for active vibration control: from a finite-element model to
its modes, the structural stage (B̂, Ā, B̄a, the rate parameter λ and the
effort parameter κ), the placement search over candidate actuator sets, the
control stage, finite-horizon maneuvers and the verification stage.

The public API (everything in ``__all__``) is imported on first use, so
``import cmsoc`` is cheap:

>>> import cmsoc
>>> study = cmsoc.load_study("configs/gantry.toml")          # doctest: +SKIP
>>> s = cmsoc.structural_case(study, study.case("caseA"))    # doctest: +SKIP
>>> s.A_bar                                                  # doctest: +SKIP
array([[ 1., -1.]])

A study can be built in Python as well (:func:`study_from_dict` takes the
tables of a configuration file), and every result has ``to_dict()`` and
``to_frame()`` (a pandas DataFrame).

References
----------
The method and every literature value in the tests follow the reference
thesis on constrained modal space optimal control (see :mod:`cmsoc.thesis`
for the full citation).
"""

from __future__ import annotations

from importlib import import_module

__version__ = "0.2.0"

_API = {
    # configuration and settings
    "load_study": "config", "study_from_dict": "config", "Study": "settings", "Case": "settings",
    "ControlSettings": "settings", "Weights": "settings", "Rayleigh": "settings", "Sensors": "settings",
    "VerificationSettings": "settings", "ManeuverSettings": "settings", "SearchSettings": "settings",
    # models from typed specs (no TOML needed)
    **{name: "model.spec" for name in ("FrameSpec", "Material", "SectionSpec", "ElementSpec", "LineSpec",
                                       "SupportSpec", "PointMassSpec", "TieSpec", "RigidBodySpec", "LumpedSpec",
                                       "MatricesSpec", "NastranSpec", "AnsysSpec", "BeamSpec")},
    "build_model": "model.build", "frame_from_arrays": "model.constructors",
    "model_from_matrices": "model.constructors", "Scenario": "settings",
    # the stages, case by case
    "structural_case": "cases", "control_case": "cases", "verify_case": "cases", "maneuver_case": "cases",
    "modal_problem": "cases", "initial_state": "cases",
    "run_search": "placement.search", "select": "selection", "Selection": "selection",
    "state_space": "statespace", "case_state_space": "statespace", "StateSpace": "statespace",
    # the numerical core
    "modal_analysis": "modal", "structural_stage": "structural", "actuator_set": "structural",
    # results and errors
    "StructuralResult": "structural", "ControlCase": "stage_results", "VerificationCase": "stage_results",
    "ManeuverCase": "stage_results", "SearchResult": "placement.search",
    "CmsocError": "errors", "InputError": "errors", "SolverError": "errors", "ControlError": "errors",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'cmsoc' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)

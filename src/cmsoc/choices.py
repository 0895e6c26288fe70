"""The one list of each fixed set of values a setting or an option takes.

The settings (:mod:`cmsoc.settings`) check their values against these lists,
the command line (:mod:`cmsoc.cli`) builds its option types from them and the
control stage takes its routes from here.  This module imports nothing, so the
command line stays light at start-up.
"""

MODEL_TYPES = ("frame2d", "frame3d", "lumped", "matrices", "ss_beam", "nastran", "ansys")
MANEUVER_METHODS = ("exact", "collocation", "qp")
VERIFICATION_METHODS = ("modal", "newmark")
SEARCH_METHODS = ("auto", "exhaustive", "branch_and_bound", "local")
SEARCH_METHOD_ALIASES = {"optimiser": "local"}          # the first wave's spelling (read by the reader only)
SEARCH_OBJECTIVES = ("score", "kappa")
SEARCH_LOADS = ("case", "envelope", "none")
DECISION_CRITERIA = ("score", "peak_force", "settling_time", "cost", "stroke")   # cost: J, or the catalogue's cost with actuator types
CANDIDATE_KINDS = ("members", "node_pairs", "keypoint_pairs", "positions", "translations")
BUNDLE_KINDS = ("none", "node")                       # search.bundles: candidates kept or dropped together
CONTROL_ROUTES = ("riccati", "operator")
SYMMETRY_AXES = ("x", "y", "z")
FORCE_LIMIT_WORDS = ("capacity",)                      # search.force_limit: a number [N] or one of these
ROBUST_KINDS = ("nominal", "worst")                    # search.robust: the nominal model, or the worst scenario
SCENARIO_MATRIX_KEYS = ("stiffness", "mass")           # scenario scale keys of a model without [materials]
CAPACITY_CODES = ("euler", "en1993", "aisc360")       # search.capacity_code: how a member's axial resistance is found
BUCKLING_CURVES = ("a0", "a", "b", "c", "d")           # sections.<s>.buckling_curve: EN 1993-1-1 Table 6.2
TUNE_KINDS = ("none", "effort")                        # search.tune: design to the limit by the effort weight

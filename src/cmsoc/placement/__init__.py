"""Placement search (issue: ``cmsoc-place search``): candidates, bulk scoring of λ and κ,
exhaustive enumeration or a combinatorial optimiser, a convex-relaxation bound on κ,
and the top sets through the control stage."""

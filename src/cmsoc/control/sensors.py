"""Output feedback through sensors (§3.3.4, Appendix B).

Position sensors y = C_d q and velocity sensors y = C_v q̇ see the modal state
N = (η, η̇) through C̃ = [C_dΦ 0; 0 C_vΦ] (A.1) (:func:`modal_sensor_matrix`).
When C̃ has full column rank 2n_m the state is N = (C̃ᵀC̃)⁻¹C̃ᵀy (A.6) — C̃ is block diagonal,
so C_dΦ and C_vΦ must each have rank n_m: at least n_m position and n_m velocity sensors on distinct
DOFs (fewer are refused when the case is built, :class:`cmsoc.settings.Case`; enough that still miss a
mode are :func:`observability`'s diagnostic) — and
F_a = −Gy (3.22) reproduces F_a = −[g_d g_v] N (A.2) with the sensor gains

    G = [g_d g_v](C̃ᵀC̃)⁻¹C̃ᵀ     (A.7)

(:func:`observability`).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as la

from ..tolerances import RANK_RTOL, relative_rank


def modal_sensor_matrix(Cd: np.ndarray, Cv: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """C̃ = [C_dΦ 0; 0 C_vΦ] of (A.1) on x = (η, η̇): position sensors y = C_d q, then velocity sensors y = C_v q̇.

    Parameters
    ----------
    Cd, Cv : (n_sd, n_dof) and (n_sv, n_dof) arrays
        Sensor rows over the DOFs.
    phi : (n_dof, n) array
        Mode shapes Φ of the modal state.

    Returns
    -------
    (n_sd + n_sv, 2n) array

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), Appendix B, eq. (A.1)
    """
    return la.block_diag(Cd @ phi, Cv @ phi)


def observability(C_tilde: np.ndarray, gains: np.ndarray, rtol: float = RANK_RTOL):
    """Sensor gains G of (A.7), G = [g_d g_v] C̃⁺, when C̃ (n_s × 2n_m) has full column rank.

    With y = C̃ N, N = (η, η̇) (A.1), the state is N = (C̃ᵀC̃)⁻¹C̃ᵀy (A.6) and
    F_a = −Gy (3.22) reproduces F_a = −[g_d g_v] N (A.2) with
    G = [g_d g_v](C̃ᵀC̃)⁻¹C̃ᵀ (A.7).  (A.6) exists only if C̃ has rank 2n_m.

    Parameters
    ----------
    C_tilde : (n_s, 2n_m) array
        Modal observability matrix C̃ = [C_dΦ C_vΦ] (A.1).
    gains : (n_a, 2n_m) array
        [g_d g_v] of the control law.
    rtol : float
        Relative tolerance of the rank test.

    Returns
    -------
    G : (n_a, n_s) array or None
        None when the sensors do not observe every modal state.
    rank : int
        Rank of C̃.
    cond : float or None
        Condition number σ_max/σ_min of C̃ (None when rank-deficient).
    diagnostic : str or None
        Why G is undefined.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3.4, eq. (3.22); Appendix B, eqs. (A.1), (A.2), (A.6), (A.7)
    """
    s = la.svdvals(C_tilde)
    k = C_tilde.shape[1]
    rank = relative_rank(C_tilde, rtol, normalise_columns=False)
    if rank < k:
        return None, rank, None, (f"sensors observe rank {rank} of the {k} modal states: (C̃ᵀC̃)⁻¹ of (A.6) does not "
                                  "exist, constant output-feedback gains G are undefined (add sensors)")
    G = la.lstsq(C_tilde.T, gains.T)[0].T if C_tilde.shape[0] == k else gains @ la.pinv(C_tilde)
    return G, rank, float(s[0] / s[k - 1]), None

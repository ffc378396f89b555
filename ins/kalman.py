"""Generic linear Kalman filter core: discretisation, prediction, Joseph-form update.

Continuous model ``dx/dt = F x + G w`` with white ``w`` of spectral density ``Q``
(``E[w(t) w(s)^T] = Q delta(t - s)``). Its discrete form over ``dt`` is
``x_{k+1} = Phi x_k + w_k``, ``E[w_k w_k^T] = Qd`` with

    Phi = expm(F dt),    Qd = int_0^dt expm(F s) G Q G^T expm(F s)^T ds.

:func:`van_loan` computes both exactly from one matrix exponential (C. F. Van Loan,
"Computing integrals involving the matrix exponential", IEEE TAC 23(3), 1978);
:func:`discretize_series` gives the truncated Taylor series used where an expm is too
dear (the navigation filter's inner loop, see :mod:`ins.errorstate`).

The update uses the innovation ``y = z - H x`` (measured minus predicted), its
covariance ``S = H P H^T + R``, the gain ``K = P H^T S^-1`` obtained by a Cholesky
solve (no explicit inverse), and the Joseph form
``P+ = (I - K H) P (I - K H)^T + K R K^T``, which stays symmetric positive definite
for any gain. ``NIS = y^T S^-1 y`` is chi-square with ``dim(y)`` degrees of freedom
when the filter is consistent. :func:`joseph_update_inplace` is the numba kernel the
navigation loop calls; :func:`update` is its numpy twin for offline use and tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ins._numba import numba

Array = NDArray[np.float64]


def van_loan(F: ArrayLike, G: ArrayLike, Q: ArrayLike, dt: float) -> tuple[Array, Array]:
    """Exact ``(Phi, Qd)`` of the continuous model; F (n, n), G (n, m), Q (m, m), dt s.

    With ``A = [[-F, G Q G^T], [0, F^T]] dt`` and ``B = expm(A)``:
    ``Phi = B22^T`` and ``Qd = Phi B12``.
    """
    F = np.asarray(F, dtype=float)
    G = np.asarray(G, dtype=float)
    Q = np.asarray(Q, dtype=float)
    n = F.shape[0]
    if F.shape != (n, n) or G.shape[0] != n or Q.shape != (G.shape[1], G.shape[1]):
        raise ValueError(f"van_loan: shapes F {F.shape}, G {G.shape}, Q {Q.shape} do not fit")
    if not dt > 0:
        raise ValueError(f"van_loan: dt = {dt!r}: expected a number > 0")
    A = np.zeros((2 * n, 2 * n))
    A[:n, :n] = -F
    A[:n, n:] = G @ Q @ G.T
    A[n:, n:] = F.T
    B = scipy.linalg.expm(A * dt)
    phi = B[n:, n:].T
    qd = phi @ B[:n, n:]
    return phi, 0.5 * (qd + qd.T)


def discretize_series(
    F: ArrayLike, G: ArrayLike, Q: ArrayLike, dt: float, order: int = 2
) -> tuple[Array, Array]:
    """Taylor-series ``(Phi, Qd)`` to ``order`` in ``dt`` (``order`` >= 1).

    ``Phi = sum_k (F dt)^k / k!`` and ``Qd = sum_k M_k dt^k / k!`` with
    ``M_1 = G Q G^T`` and ``M_{k+1} = F M_k + M_k F^T`` (the series of the Van Loan
    integral). Order 1 is ``Phi = I + F dt``, ``Qd = G Q G^T dt``.
    """
    if order < 1:
        raise ValueError(f"discretize_series: order = {order!r}: expected an integer >= 1")
    F = np.asarray(F, dtype=float)
    G = np.asarray(G, dtype=float)
    Q = np.asarray(Q, dtype=float)
    n = F.shape[0]
    phi = np.eye(n)
    term = np.eye(n)
    m = G @ Q @ G.T
    qd = np.zeros((n, n))
    fact = 1.0
    for k in range(1, order + 1):
        fact *= k
        term = term @ F * dt / k
        phi = phi + term
        qd = qd + m * dt**k / fact
        m = F @ m + m @ F.T
    return phi, 0.5 * (qd + qd.T)


def predict(x: ArrayLike, P: ArrayLike, phi: ArrayLike, qd: ArrayLike) -> tuple[Array, Array]:
    """Time update ``x = Phi x``, ``P = Phi P Phi^T + Qd`` (symmetrised)."""
    ph = np.asarray(phi, dtype=float)
    x_new = ph @ np.asarray(x, dtype=float)
    P_new = ph @ np.asarray(P, dtype=float) @ ph.T + np.asarray(qd, dtype=float)
    return x_new, 0.5 * (P_new + P_new.T)


def normalised_squares(e: ArrayLike, P: ArrayLike) -> Array:
    """``e^T P^-1 e`` over leading axes: ``e`` (..., k), ``P`` (..., k, k), through a solve.

    The NEES of an estimation error against its covariance, or the NIS of an innovation
    against ``S``: chi-square with ``k`` degrees of freedom where the filter is consistent.
    A series of epochs is one call (``e`` (m, k), ``P`` (m, k, k)); no explicit inverse.
    """
    e = np.asarray(e, dtype=float)
    P = np.asarray(P, dtype=float)
    if P.shape != e.shape + e.shape[-1:]:
        raise ValueError(f"normalised_squares: e {e.shape} and P {P.shape}: expected P (..., k, k)")
    return np.einsum("...i,...i->...", e, np.linalg.solve(P, e[..., None])[..., 0])


@dataclass(frozen=True)
class UpdateResult:
    """Outcome of one measurement update."""

    x: Array  #: (n,) updated state
    P: Array  #: (n, n) updated covariance
    innovation: Array  #: (m,) y = z - H x
    S: Array  #: (m, m) innovation covariance
    nis: float  #: y^T S^-1 y


def update(x: ArrayLike, P: ArrayLike, z: ArrayLike, H: ArrayLike, R: ArrayLike) -> UpdateResult:
    """Joseph-form update with a Cholesky solve; x (n,), P (n, n), z (m,), H (m, n), R (m, m)."""
    x = np.asarray(x, dtype=float)
    P = np.asarray(P, dtype=float)
    H = np.atleast_2d(np.asarray(H, dtype=float))
    R = np.atleast_2d(np.asarray(R, dtype=float))
    z = np.atleast_1d(np.asarray(z, dtype=float))
    y = z - H @ x
    PHt = P @ H.T
    S = H @ PHt + R
    S = 0.5 * (S + S.T)
    try:
        cho = scipy.linalg.cho_factor(S, lower=True)
    except np.linalg.LinAlgError as exc:
        raise ValueError("update: innovation covariance S is not positive definite") from exc
    K = scipy.linalg.cho_solve(cho, PHt.T).T
    A = np.eye(x.size) - K @ H
    P_new = A @ P @ A.T + K @ R @ K.T
    nis = float(y @ scipy.linalg.cho_solve(cho, y))
    return UpdateResult(x + K @ y, 0.5 * (P_new + P_new.T), y, S, nis)


@numba.njit(cache=True)
def cholesky_inplace(S: Array) -> bool:
    """Lower Cholesky factor of a small SPD matrix, written over ``S``; False if not SPD."""
    m = S.shape[0]
    for j in range(m):
        d = S[j, j]
        for k in range(j):
            d -= S[j, k] * S[j, k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        S[j, j] = d
        for i in range(j + 1, m):
            s = S[i, j]
            for k in range(j):
                s -= S[i, k] * S[j, k]
            S[i, j] = s / d
        for i in range(j):
            S[i, j] = 0.0
    return True


@numba.njit(cache=True)
def cholesky_solve_inplace(L: Array, b: Array) -> None:
    """Solve ``L L^T x = b`` for a vector ``b`` (m,), written over ``b``."""
    m = L.shape[0]
    for i in range(m):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * b[k]
        b[i] = s / L[i, i]
    for i in range(m - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, m):
            s -= L[k, i] * b[k]
        b[i] = s / L[i, i]


@numba.njit(cache=True)
def joseph_update_inplace(dx: Array, P: Array, y: Array, H: Array, R: Array, S_out: Array) -> float:
    """Joseph-form update of ``dx`` (n,) and ``P`` (n, n) in place; returns the NIS.

    ``y`` (m,) is the innovation ``z - H dx`` already formed by the caller, H (m, n),
    R (m, m). ``S_out`` (m, m) receives ``H P H^T + R``. Returns -1 (and changes
    nothing) when S is not positive definite.
    """
    n = P.shape[0]
    m = y.shape[0]
    PHt = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for k in range(n):
                if H[j, k] != 0.0:
                    s += P[i, k] * H[j, k]
            PHt[i, j] = s
    L = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            s = R[i, j]
            for k in range(n):
                if H[i, k] != 0.0:
                    s += H[i, k] * PHt[k, j]
            L[i, j] = s
    for i in range(m):
        for j in range(i):
            a = 0.5 * (L[i, j] + L[j, i])
            L[i, j] = a
            L[j, i] = a
    S_out[:, :] = L
    if not cholesky_inplace(L):
        return -1.0
    # K^T = S^-1 (P H^T)^T, column by column of PHt^T.
    K = np.empty((n, m))
    col = np.empty(m)
    for i in range(n):
        for j in range(m):
            col[j] = PHt[i, j]
        cholesky_solve_inplace(L, col)
        for j in range(m):
            K[i, j] = col[j]
    w = y.copy()
    cholesky_solve_inplace(L, w)
    nis = 0.0
    for j in range(m):
        nis += y[j] * w[j]
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += K[i, j] * y[j]
        dx[i] += s
    # Joseph form with A = I - K H, never formed:
    # AP = P - K (H P);  P+ = AP - (AP H^T) K^T + K R K^T.
    AP = P.copy()
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(m):
                s += K[i, k] * PHt[j, k]  # (H P)[k, j] = PHt[j, k]
            AP[i, j] -= s
    APHt = np.empty((n, m))
    for i in range(n):
        for k in range(m):
            s = 0.0
            for j in range(n):
                if H[k, j] != 0.0:
                    s += AP[i, j] * H[k, j]
            APHt[i, k] = s
    KR = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for k in range(m):
                s += K[i, k] * R[k, j]
            KR[i, j] = s
    for i in range(n):
        for j in range(i, n):
            s = AP[i, j]
            for k in range(m):
                s += -APHt[i, k] * K[j, k] + KR[i, k] * K[j, k]
            t = AP[j, i]
            for k in range(m):
                t += -APHt[j, k] * K[i, k] + KR[j, k] * K[i, k]
            s = 0.5 * (s + t)
            P[i, j] = s
            P[j, i] = s
    return nis


@numba.njit(cache=True)
def sparse_left_mul(Phi, X, pattern, out):
    """Set ``out = Phi X`` for a sparse (15, 15) ``Phi``; ``X`` and ``out`` (15, m).

    Row i of ``Phi`` is non-zero only in the column ranges ``pattern[i, 0:2]`` and
    ``pattern[i, 2:4]``.
    """
    for i in range(Phi.shape[0]):
        lo1, hi1, lo2, hi2 = pattern[i, 0], pattern[i, 1], pattern[i, 2], pattern[i, 3]
        for j in range(X.shape[1]):
            s = 0.0
            for k in range(lo1, hi1):
                s += Phi[i, k] * X[k, j]
            for k in range(lo2, hi2):
                s += Phi[i, k] * X[k, j]
            out[i, j] = s

"""Schmidt-Kalman consider parameters and the heading-frame reset of the navigation filter.

Consider parameters (Schmidt-Kalman, :data:`N_CONSIDER`): per-run constants the 15-state
model does not estimate, whose covariance with the error state ``pxc`` (15, nc) is carried
(the parameters themselves are never updated): the gyro and accelerometer scale-factor
errors and misalignments of :class:`ins.imu_model.ImuErrorModel` (driven by the measured
rate and the dynamic specific force, :func:`consider_propagate`) and the odometer's scale
error (in its innovation, :func:`schmidt_update`). Every update is a Schmidt update with a
gain mask; the ZUPT and ZARU updates do not correct the heading (nothing observes it at a
standstill; their yaw gain only feeds on correlations that unmodelled errors built up).
Zero consider variances give back the plain 15-state filter.

Aid-model parameters (indices :data:`NHC_POINT`, :data:`NHC_SLIP`, :data:`ODO_POINT`,
:data:`ODO_TURN`; off unless estimated, ``AidConfig.estimate_aid_params``): the effective
point of a tyre is no fixed mark on the car. The NHC point's forward position and the slip
coefficient of its lateral velocity, the odometer point's lateral position (where a
differential wheel-radius error puts it) and a turn coefficient of its speed enter the
innovations only, through ``omega x l`` and ``omega_z v_x``: their columns are written by
the filter loop, with the rate of two samples back. Why they matter: in a turn the NHC's
lever term reads a gyro z scale-factor error ``s`` as ``s l_x omega_z``, the same as a
forward error of its point, and through the scale factor's consider columns the filter
answers a lateral residual of that form with the turned angle so far times it, a heading
error. On ``triangle-3-stops`` (paper profile, seeds 1-30) estimating gz with the NHC
point and slip takes zupt+nhc from 2.03 to 1.41 m median final error (zupt: 1.51 m; over
60 seeds, paired, zupt+nhc ends 0.39 m closer than zupt, se 0.15). But the heading then
turns overconfident (zupt+nhc attitude NEES 5.3, as with gz alone), and the odometer costs
(zupt+nhc+odo 1.95 m, its heading +7 deg on average), so they are off by default
(results/findings.md, "Estimated scale factors").

Reset of the heading frame (:func:`reset_frame`, after every correction): a car's heading
error is unobservable as a whole, and the velocity and position errors it causes are a
rotation of the true ones, ``dv = [v x] psi`` to first order, about the current estimate
``v^``. When a correction moves the estimate by ``d_v`` (``d_r``), those rotation terms
move with it: ``dv <- dv + (d_v x e_D) psi_D``, ``dr <- dr + (d_r x e_D) psi_D``, i.e.
``P <- G P G^T`` with the reset Jacobian G. This is the invariant (rotation-consistent)
error of Barrau and Bonnabel's invariant EKF, applied to the heading: without it, each
small correction leaves P with the rotation structure of an estimate the filter no longer
holds, and the filter gains heading information that does not exist. Measured on a
model-matched synthetic drive that stops in every corner (tests/test_aids.py, 12 seeds):
NEES means 6.7 / 5.4 / 5.9 (position, velocity, attitude; 3 expected) without the reset,
3.9 / 3.1 / 3.1 with it. The tilt columns are left alone:
tilt is observable through gravity, and at a ZUPT after an unaided leg (metres per second
of velocity correction) the first-order reset of the tilt columns is far off (measured:
tilt NEES 20-100).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ins._numba import numba
from ins.kalman import cholesky_inplace, cholesky_solve_inplace, sparse_left_mul
from ins.measurements import BG, DR, DV, N_STATES, PSI

if TYPE_CHECKING:
    from ins.errorstate import FilterNoise

Array = NDArray[np.float64]


#: Consider parameters (Schmidt: their covariance with the error state is carried, they are
#: never estimated), index: 0 the odometer's relative scale error; 1-3 the gyro scale
#: factor errors (x, y, z); 4-9 the gyro misalignments m_ij (axis i reads m_ij omega_j),
#: (i, j) = (0,1), (0,2), (1,0), (1,2), (2,0), (2,1); 10-12 and 13-18 the same for the
#: accelerometer (acting on the specific force less the gravity it reads at rest); 19-22
#: the aid-model parameters (module docstring); 23-25 the odometer's tick rounding and
#: rolling radius (below); 26 the damped vertical channel's reference height (below); 27-29
#: the GNSS fixes' correlated error (below); 30-35 the A/D's rest offsets (below). The
#: filter carries 27 columns, 30 with GNSS's, 36 with the offsets (a quantised model).
N_CONSIDER = 36
#: consider indices of the NHC point's model: 19 its forward position error (m, the point
#: at ``l + (c, 0, 0)``), 20 its slip coefficient error (s, ``v_y = (slip + c) w_z v_x``)
NHC_POINT, NHC_SLIP = 19, 20
#: the odometer's: 21 its point's lateral position error (m, at ``l + (0, c, 0)``), 22 a
#: turn coefficient (s: it reads ``v_x + c w_z v_x``)
ODO_POINT, ODO_TURN = 21, 22
#: the odometer's tick rounding, m (``OdometerData.tick_sigma_m``): 23 that of the previous
#: reading, 24 this reading's. A speed is the distance between two readings over their
#: interval, ``(s_k + e_k - s_(k-1) - e_(k-1)) / T``: its rounding is a difference of two,
#: the same ``e`` at the end of one interval and the start of the next, so the speeds' noise
#: is correlated (lag 1: -0.5) and has no power at low frequency. Estimated (the augmented
#: state): each odometer update takes 24 fresh, and 24 then becomes 23 for the next.
ODO_TICK, ODO_TICK_NEXT = 23, 24
#: the odometer's rolling-radius error, m/s (``AidConfig.odo_roll_sigma``): the wheels' speed
#: less the car's, a Gauss-Markov error (the tyres' radius changes with the load), estimated.
ODO_ROLL = 25
#: the error of the damped vertical channel's reference height, m, down (26): the loop pulls
#: the height to a reference (ins.strapdown, ``damped``), whose error - the surveyed start
#: height's, where the reference is the start - the loop keeps. Taken as exact, the loop's
#: ``F[2, 2] = -k1`` shrinks the height variance to nothing while the error stays
#: (``static-60``, ``paper-matched``, 30 seeds: the height NEES 152 of 1). It enters as
#: ``d dr_D/dt += k1 c``, ``d dv_D/dt += k2 c`` (ins.errorstate, "Vertical channel").
VREF = 26
#: the GNSS fixes' correlated error, N, E, D m (27-29; ``GnssData.corr_sigma_m``): the slow
#: part of a receiver's error (multipath, atmosphere), a first-order Gauss-Markov error per
#: axis, estimated. Without it a fix a second is taken as independent of the last, and the
#: filter soon claims a position the fixes' common error does not allow.
GNSS_ERR = 27
#: an undithered A/D's rest offsets (30-32 accelerometer x, y, z, m/s^2; 33-35 gyro, rad/s):
#: at a standstill a sample's error is its bias plus a constant of up to half a count, new
#: at every stop and gone when the car moves (ins.errorstate, "Rest offset"): a fresh
#: parameter at each stop, acting on the samples only while the car stands.
REST_OFF = 30
_MIS_PAIRS = np.array([[0, 1], [0, 2], [1, 0], [1, 2], [2, 0], [2, 1]], dtype=np.int64)


def consider_variances(model_noise: FilterNoise, odo_scale: float) -> Array:
    """Variances (N_CONSIDER,) of the consider parameters (see :data:`N_CONSIDER`)."""
    out = np.zeros(N_CONSIDER)
    out[0] = odo_scale**2
    for base, sf, mis in ((1, model_noise.sf_g, model_noise.mis_g),
                          (10, model_noise.sf_a, model_noise.mis_a)):  # fmt: skip
        out[base : base + 3] = np.asarray(sf, float) ** 2
        out[base + 3 : base + 9] = np.asarray(mis, float)[_MIS_PAIRS[:, 0]] ** 2
    return out


@numba.njit(cache=True)
def consider_propagate(P, Phi, pxc, Pcc, C, w, fd, dt, pattern, A):
    """Carry the consider block through one step; ``P`` already holds ``Phi P Phi^T + Qd``.

    ``d psi/dt = -C dw`` with ``dw_i = s_i w_i + m_ij w_j`` (gyro scale factor and
    misalignment on the compensated rate ``w`` (3,)), ``d dv/dt = C df`` likewise on the
    dynamic specific force ``fd`` (3,) (the step's own: ins.errorstate, "Consider
    propagation"): ``G = d x / d c`` over the step (15, nc) is
    non-zero in the psi and dv rows. ``pxc <- Phi pxc + G Pcc`` and
    ``P += (Phi pxc) G^T + G (Phi pxc)^T + G Pcc G^T``; ``Pcc`` (nc, nc), constant
    parameters, is unchanged. ``A`` (15, nc) is scratch.
    """
    n = N_STATES
    nc = pxc.shape[1]
    sparse_left_mul(Phi, pxc, pattern, A)  # A = Phi pxc
    # G rows 0-2: psi (gyro parameters 1-9), rows 3-5: dv (accelerometer parameters 10-18).
    G = np.zeros((6, nc))
    for r in range(3):
        for i in range(3):
            G[r, 1 + i] = -C[r, i] * w[i] * dt
            G[3 + r, 10 + i] = C[r, i] * fd[i] * dt
        for q in range(6):
            i, j = _MIS_PAIRS[q, 0], _MIS_PAIRS[q, 1]
            G[r, 4 + q] = -C[r, i] * w[j] * dt
            G[3 + r, 13 + q] = C[r, i] * fd[j] * dt
    GP = np.zeros((6, nc))  # G Pcc
    for r in range(6):
        lo, hi = (1, 10) if r < 3 else (10, 19)
        for c in range(nc):
            s = 0.0
            for e in range(lo, hi):
                s += G[r, e] * Pcc[e, c]
            GP[r, c] = s
    for r in range(6):
        lo, hi = (1, 10) if r < 3 else (10, 19)
        row = (PSI + r) if r < 3 else (DV + r - 3)
        for i in range(n):
            s = 0.0
            for c in range(lo, hi):
                s += A[i, c] * G[r, c]
            P[i, row] += s
            P[row, i] += s
        for q in range(6):
            lq, hq = (1, 10) if q < 3 else (10, 19)
            s = 0.0
            for c in range(lq, hq):
                s += GP[r, c] * G[q, c]
            P[row, (PSI + q) if q < 3 else (DV + q - 3)] += s
    for i in range(n):
        for c in range(nc):
            pxc[i, c] = A[i, c]
    for r in range(6):
        row = (PSI + r) if r < 3 else (DV + r - 3)
        for c in range(nc):
            pxc[row, c] += GP[r, c]


@numba.njit(cache=True)
def lever_consider_columns(H, w, hc):
    """Gyro scale-factor and misalignment columns ``hc`` (k, nc) of a lever-arm term.

    A body-velocity measurement at a lever arm predicts ``(w^ x l)`` with the compensated
    rate; the rate error ``dw_i = s_i w_i + m_ij w_j`` enters exactly as the gyro-bias
    error does, so its columns are the bias columns of ``H`` (k, 15) times the rate:
    ``hc[:, 1+i] = H[:, BG+i] w_i``, ``hc[:, 4+q] = H[:, BG+i] w_j`` for pair q = (i, j).
    Only the gyro columns (1-9) are written.

    ``w`` (3,) must be a rate whose noise is independent of the innovation's: the filter
    passes the compensated rate of two samples back. With the rate of the lever term itself
    the product ``K y`` carries ``hc y``, whose noise part has the mean ``H_bg^2 sigma_w^2``
    whatever the rate: an errors-in-variables bias, of one sign set by the accumulated yaw
    (through ``pxc``). Measured on the corner-stop drive of tests/test_aids.py with gyro
    white noise alone: the final heading 4.7-5.3 deg off on every seed with the lever
    term's rate, 0.8-1.1 deg with the lagged one (0.5-1.4 deg without the columns).
    """
    for r in range(H.shape[0]):
        for i in range(3):
            hc[r, 1 + i] = H[r, BG + i] * w[i]
        for q in range(6):
            hc[r, 4 + q] = H[r, BG + _MIS_PAIRS[q, 0]] * w[_MIS_PAIRS[q, 1]]


@numba.njit(cache=True)
def schmidt_update(dx, dc, P, pxc, Pcc, y, H, hc, R, S_out, keep, est, cxv):
    """Schmidt-Kalman update with consider block and gain masks; returns the NIS (-1: not PD).

    The innovation ``y = H dx + hc c + v`` (m,) depends on the error state (H (m, 15)),
    on the parameters ``c`` (``hc`` (m, nc); covariance ``pxc`` (15, nc) with the state,
    ``Pcc`` (nc, nc)) and white noise (R). Gains ``K = Cxy S^-1`` and ``Kc = Ccy S^-1``
    with ``Cxy = P H^T + pxc hc^T``, ``Ccy = pxc^T H^T + Pcc hc^T``; rows of states with
    ``keep[i] == 0`` and of parameters with ``est[c] == 0`` (considered, not estimated)
    zeroed. The covariances are exact for any such gain (the Joseph form):
    ``P+ = P - K Cxy^T - Cxy K^T + K S K^T``,
    ``pxc+ = pxc - K Ccy^T - Cxy Kc^T + K S Kc^T``,
    ``Pcc+ = Pcc - Kc Ccy^T - Ccy Kc^T + Kc S Kc^T``. ``dx += K y``, ``dc += Kc y``. With
    every ``est`` zero the parameters are not updated (the Schmidt filter), so they stay
    independent: then only the diagonal of ``Pcc`` is read. With every ``keep`` and ``est``
    one this is the Kalman update of the augmented state. ``cxv`` (15, m) is the covariance
    of the error state with the measurement noise (zero for most measurements; a ZARU's
    noise is the gyro sample that the attitude has integrated): it adds to ``Cxy``, and
    ``H cxv + cxv^T H^T`` to ``S``; the Joseph form above holds as it is.
    """
    n = P.shape[0]
    m = y.shape[0]
    nc = pxc.shape[1]
    Cxy = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for k in range(n):
                if H[j, k] != 0.0:
                    s += P[i, k] * H[j, k]
            for c in range(nc):
                s += pxc[i, c] * hc[j, c]
            Cxy[i, j] = s + cxv[i, j]
    n_est = 0
    for c in range(nc):
        if est[c] != 0.0:
            n_est += 1
    # c-side cross term: Ccy = cov(c, y) = (H pxc + hc Pcc)^T, (nc, m).
    Ccy = np.zeros((nc, m))
    for c in range(nc):
        for j in range(m):
            if n_est:  # estimates correlate the parameters: Pcc is full
                s = 0.0
                for e in range(nc):
                    if hc[j, e] != 0.0:
                        s += Pcc[c, e] * hc[j, e]
            else:  # independent: Pcc stays diagonal
                s = Pcc[c, c] * hc[j, c]
            for k in range(n):
                if H[j, k] != 0.0:
                    s += H[j, k] * pxc[k, c]
            Ccy[c, j] = s
    for i in range(m):
        for j in range(m):
            s = R[i, j]
            for k in range(n):
                if H[i, k] != 0.0:
                    s += H[i, k] * Cxy[k, j]  # holds H cxv
                if H[j, k] != 0.0:
                    s += cxv[k, i] * H[j, k]  # its transpose, cxv^T H^T
            for c in range(nc):
                s += hc[i, c] * Ccy[c, j]
            S_out[i, j] = s
    for i in range(m):
        for j in range(i):
            a = 0.5 * (S_out[i, j] + S_out[j, i])
            S_out[i, j] = a
            S_out[j, i] = a
    Si = np.empty((m, m))
    if m == 1:
        if not S_out[0, 0] > 0.0:
            return -1.0
        Si[0, 0] = 1.0 / S_out[0, 0]
    elif m == 2:
        det = S_out[0, 0] * S_out[1, 1] - S_out[0, 1] * S_out[1, 0]
        if not (S_out[0, 0] > 0.0 and det > 0.0):
            return -1.0
        Si[0, 0] = S_out[1, 1] / det
        Si[1, 1] = S_out[0, 0] / det
        Si[0, 1] = Si[1, 0] = -S_out[0, 1] / det
    else:
        L = S_out.copy()
        if not cholesky_inplace(L):
            return -1.0
        col = np.empty(m)
        for j in range(m):
            col[:] = 0.0
            col[j] = 1.0
            cholesky_solve_inplace(L, col)
            for i in range(m):
                Si[i, j] = col[i]
    nis = 0.0
    for i in range(m):
        for j in range(m):
            nis += y[i] * Si[i, j] * y[j]
    K = _masked_gain(Cxy, Si, keep, y, dx)
    KS = _joseph_symmetric(P, K, Cxy, S_out)
    Kc = _masked_gain(Ccy, Si, est, y, dc) if n_est else np.zeros((0, m))
    for i in range(n):
        for c in range(nc):
            s = 0.0
            for k in range(m):
                s += K[i, k] * Ccy[c, k]
            pxc[i, c] -= s
    if n_est:
        for i in range(n):
            for c in range(nc):
                if est[c] == 0.0:
                    continue
                s = 0.0
                for k in range(m):
                    s += (Cxy[i, k] - KS[i, k]) * Kc[c, k]
                pxc[i, c] -= s
        _joseph_symmetric(Pcc, Kc, Ccy, S_out)
    return nis


@numba.njit(cache=True, inline="always")
def _masked_gain(Cxy, Si, mask, y, d):
    """Return ``K = Cxy S^-1`` (r, m) with the rows where ``mask == 0`` zeroed; ``d += K y``."""
    r, m = Cxy.shape
    K = np.zeros((r, m))
    for i in range(r):
        if mask[i] == 0.0:
            continue
        for j in range(m):
            s = 0.0
            for k in range(m):
                s += Cxy[i, k] * Si[k, j]
            K[i, j] = s
        s = 0.0
        for j in range(m):
            s += K[i, j] * y[j]
        d[i] += s
    return K


@numba.njit(cache=True, inline="always")
def _joseph_symmetric(X, K, Cxy, S):
    """``X += -K Cxy^T - Cxy K^T + (K S) K^T``, kept symmetric; returns ``K S``.

    The Joseph form for an arbitrary gain ``K`` (r, m) of a block ``X`` (r, r) whose
    covariance with the innovation is ``Cxy`` (r, m); ``S`` (m, m) the innovation's.
    """
    r, m = K.shape
    KS = np.zeros((r, m))
    for i in range(r):
        for j in range(m):
            s = 0.0
            for k in range(m):
                s += K[i, k] * S[k, j]
            KS[i, j] = s
    for i in range(r):
        for j in range(i, r):
            s = X[i, j]
            for k in range(m):
                s += -K[i, k] * Cxy[j, k] - Cxy[i, k] * K[j, k] + KS[i, k] * K[j, k]
            X[i, j] = s
            X[j, i] = s
    return KS


@numba.njit(cache=True)
def reset_frame(P, pxc, dx):
    """Heading-frame reset for the correction ``dx`` (15,), which moves the estimate by ``-dx``.

    With ``d`` the horizontal move of the position (``-dx[0:2]``, NED m) or the velocity
    (``-dx[3:5]``, m/s): ``P <- G P G^T``, ``pxc <- G pxc`` with ``G = I + E``, E holding
    ``d x e_D = (d_E, -d_N, 0)`` in the dr and dv rows, column psi_D (module docstring).
    The vertical moves do not enter, so a held vertical channel needs no special case.
    """
    n = P.shape[0]
    nc = pxc.shape[1]
    yaw = PSI + 2
    for row in (DR, DV):
        m0, m1 = -dx[row + 1], dx[row]  # d x e_D with d = -dx
        for c in range(n):  # A = G P: rows of the block
            P[row, c] += m0 * P[yaw, c]
            P[row + 1, c] += m1 * P[yaw, c]
        for r in range(n):  # A G^T: columns of the block
            P[r, row] += m0 * P[r, yaw]
            P[r, row + 1] += m1 * P[r, yaw]
        for c in range(nc):
            pxc[row, c] += m0 * pxc[yaw, c]
            pxc[row + 1, c] += m1 * pxc[yaw, c]

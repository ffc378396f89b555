"""The paper's sensor-correction pre-filter (eq. 9-12), one Kalman filter per axis.

It separates the measured quantity from the exponential warm-up bias. The printed
state vector and matrices of eq. 9-12 are garbled; this is the consistent form derived
here. One axis of one sensor (a gyro rate in rad/s, or a specific force in m/s^2) measures
``z = s + e + v``: the true quantity ``s``, the warm-up bias ``e`` and white
noise ``v``.

Bias. The LM calibration fits ``e(t) = C1 (1 - exp(-t/tau)) + C2`` (t from power-on).
Differentiating, ``de/dt = (C1/tau) exp(-t/tau) = (u - e)/tau`` with the constant input
``u = C1 + C2`` (the settled bias) and ``e(0) = C2``: a first-order lag driven by u. A
white ``w_e`` (density ``q_e``) lets the bias wander off the fitted curve.

Kinematics. ``s`` is modelled as a polynomial of degree ``order``: its ``order``-th
derivative is a random walk, ``d s^(order) / dt = w_s`` (density ``q_s``): order 1 is
the constant-rate-of-change model (s, ds/dt).

State, ``n = order + 2``: ``x = [s, s', ..., s^(order), e]``.

    F = [[J, 0], [0, -1/tau]],  J the (order+1) shift matrix (J[i, i+1] = 1),
    B = [0, ..., 0, 1/tau]^T  (input u),
    G = [[0, 0], ..., [1, 0], [0, 1]]  (w_s drives s^(order), w_e drives e),
    Q = diag(q_s, q_e),  H = [1, 0, ..., 0, 1],  R = r.

Discretised exactly for the sample interval dt (:func:`ins.kalman.van_loan`); the input
enters as ``e_{k+1} = exp(-dt/tau) e_k + (1 - exp(-dt/tau)) u``. The bias is observable
only through its prior: the calibration (C1, C2, tau) gives ``e(t0)``, its 1-sigma
``sigma_e0`` and the curve it follows; the polynomial kinematics of ``s`` then absorbs the
vehicle's motion. Outputs: the filtered quantity ``s_hat`` and the compensated samples
``z - e_hat``.

Tuning from :class:`ins.imu_model.ImuErrorModel`: ``r = N^2 / dt`` (white-noise density
N seen at the sample rate), ``q_e = 2 sigma_d^2 / tau_d`` (the bias Gauss-Markov drift);
``q_s`` is a vehicle-dynamics choice (default below), not a sensor property.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ins import kalman
from ins._numba import numba

Array = NDArray[np.float64]


@dataclass(frozen=True)
class WarmupBias:
    """Fitted warm-up bias of one axis: ``e(t) = c1 (1 - exp(-t/tau_s)) + c2``, sensor units."""

    c1: float
    c2: float
    tau_s: float

    def __post_init__(self) -> None:
        if not self.tau_s > 0:
            raise ValueError(f"WarmupBias.tau_s = {self.tau_s!r}: expected a number > 0")

    @classmethod
    def from_fit(cls, fit) -> WarmupBias:  # noqa: ANN001 - ins.calibrate.WarmupFit (c1, c2, tau)
        """Take the LM fit of one axis (:class:`ins.calibrate.WarmupFit`)."""
        return cls(float(fit.c1), float(fit.c2), float(fit.tau))

    def at(self, t_on: ArrayLike) -> Array:
        """Bias at times since power-on ``t_on`` (s)."""
        return self.c1 * (1.0 - np.exp(-np.asarray(t_on, dtype=float) / self.tau_s)) + self.c2


@dataclass(frozen=True)
class PrefilterTuning:
    """Noise parameters of one axis (sensor units u: rad/s or m/s^2)."""

    r: float  #: measurement noise variance per sample, u^2
    q_s: float  #: density driving the highest derivative, u^2 / s^(2 order + 1)
    q_e: float  #: bias wander density, u^2 / s
    sigma_e0: float  #: 1-sigma of the bias at the first sample (calibration residual), u
    order: int = 1  #: number of derivatives of s in the state

    def __post_init__(self) -> None:
        if not (self.r > 0 and self.q_s > 0 and self.q_e >= 0 and self.sigma_e0 > 0):
            raise ValueError(
                f"PrefilterTuning {self}: expected r > 0, q_s > 0, q_e >= 0, sigma_e0 > 0"
            )
        if self.order not in (0, 1, 2):
            raise ValueError(f"PrefilterTuning.order = {self.order!r}: expected 0, 1 or 2")


#: Default kinematic densities for a car, by sensor: angular jerk ~ (1 rad/s^2)^2/s for
#: rates, longitudinal jerk ~ (3 m/s^3)^2/s for accelerations (order 1).
DEFAULT_Q_S = {"gyro": 1.0, "accel": 9.0}


def tuning_from_error_model(
    model,
    sensor: str,
    axis: int,
    dt: float,
    sigma_e0: float,
    q_s: float | None = None,
    order: int = 1,
) -> PrefilterTuning:
    """Tuning of one axis (0, 1, 2) of ``sensor`` ("gyro" or "accel") from an ImuErrorModel."""
    if sensor not in ("gyro", "accel"):
        raise ValueError(f"sensor = {sensor!r}: expected 'gyro' or 'accel'")
    unit = "rad_s" if sensor == "gyro" else "m_s2"
    noise = getattr(model, f"{sensor}_noise_density_{unit}_rthz")[axis]
    drift = getattr(model, f"{sensor}_bias_drift_{unit}")[axis]
    tau = getattr(model, f"{sensor}_bias_corr_time_s")[axis]
    return PrefilterTuning(
        r=max(noise**2 / dt, 1e-30),
        q_s=DEFAULT_Q_S[sensor] if q_s is None else q_s,
        q_e=2.0 * drift**2 / tau,
        sigma_e0=sigma_e0,
        order=order,
    )


def model_matrices(
    warmup: WarmupBias, tuning: PrefilterTuning
) -> tuple[Array, Array, Array, Array, Array]:
    """Continuous ``(F, B, G, Q, H)`` of the module docstring."""
    d = tuning.order
    n = d + 2
    F = np.zeros((n, n))
    for i in range(d):
        F[i, i + 1] = 1.0
    F[-1, -1] = -1.0 / warmup.tau_s
    B = np.zeros(n)
    B[-1] = 1.0 / warmup.tau_s
    G = np.zeros((n, 2))
    G[d, 0] = 1.0
    G[-1, 1] = 1.0
    Q = np.diag([tuning.q_s, tuning.q_e])
    H = np.zeros((1, n))
    H[0, 0] = 1.0
    H[0, -1] = 1.0
    return F, B, G, Q, H


@numba.njit(cache=True)
def _run(z, phi, qd, gu, H, r, x, P, s_out, e_out, ss_out, se_out):  # pragma: no cover - numba
    n = x.shape[0]
    R = np.full((1, 1), r)
    S = np.empty((1, 1))
    y = np.empty(1)
    dx = np.zeros(n)
    for k in range(z.shape[0]):
        if k > 0:
            x[:] = phi @ x + gu
            P[:, :] = phi @ P @ phi.T + qd
        if not np.isnan(z[k]):  # NaN: no measurement (a sample put back for a dropped one)
            y[0] = z[k] - x[0] - x[n - 1]
            dx[:] = 0.0
            kalman.joseph_update_inplace(dx, P, y, H, R, S)
            x += dx
        s_out[k] = x[0]
        e_out[k] = x[n - 1]
        ss_out[k] = np.sqrt(P[0, 0])
        se_out[k] = np.sqrt(P[n - 1, n - 1])


@dataclass(frozen=True)
class PrefilterResult:
    """Per-sample outputs of one axis, shape (n,)."""

    s: Array  #: filtered quantity s_hat
    bias: Array  #: bias estimate e_hat
    compensated: Array  #: z - e_hat
    sigma_s: Array  #: 1-sigma of s_hat
    sigma_bias: Array  #: 1-sigma of e_hat


class Prefilter:
    """Streaming pre-filter of one axis; :meth:`run` may be called on consecutive chunks."""

    def __init__(self, warmup: WarmupBias, tuning: PrefilterTuning, dt: float, t0_on: float = 0.0):
        if not dt > 0:
            raise ValueError(f"dt = {dt!r}: expected a number > 0")
        F, B, G, Q, H = model_matrices(warmup, tuning)
        phi, qd = kalman.van_loan(F, G, Q, dt)
        self.phi, self.qd = np.ascontiguousarray(phi), np.ascontiguousarray(qd)
        u = warmup.c1 + warmup.c2
        self.gu = np.zeros(F.shape[0])
        self.gu[-1] = (1.0 - np.exp(-dt / warmup.tau_s)) * u
        self.H = H
        self.r = tuning.r
        self.x = np.zeros(F.shape[0])
        self.x[-1] = float(warmup.at(t0_on))
        p0 = np.full(F.shape[0], 1e2 * max(tuning.r, 1e-12))  # s and derivatives: diffuse
        p0[-1] = tuning.sigma_e0**2
        self.P = np.diag(p0)
        self._first = True

    def run(self, z: ArrayLike, missing: ArrayLike | None = None) -> PrefilterResult:
        """Filter the next chunk of samples ``z`` (n,), sensor units.

        ``missing`` (n,) bool marks samples that are no measurement (put back for dropped
        ones, ``ins.io.bridge_gaps``): the filter only predicts through them, and their
        compensated value is their own less the predicted bias.
        """
        z = np.ascontiguousarray(z, dtype=float)
        n = z.shape[0]
        zk = z
        if missing is not None and np.any(missing):
            zk = np.where(np.asarray(missing, bool).reshape(n), np.nan, z)
            if np.isnan(zk[0]) and self._first:
                raise ValueError("Prefilter.run: the first sample is missing")
        out = [np.empty(n) for _ in range(4)]
        if n:
            if self._first:
                self.x[0] = z[0] - self.x[-1]
                self._first = False
            else:  # the kernel predicts from sample 1 on: predict into this chunk's first sample
                self.x[:] = self.phi @ self.x + self.gu
                self.P[:, :] = self.phi @ self.P @ self.phi.T + self.qd
            _run(zk, self.phi, self.qd, self.gu, self.H, self.r, self.x, self.P, *out)
        s, e, ss, se = out
        return PrefilterResult(s, e, z - e, ss, se)


def prefilter(
    z: ArrayLike,
    dt: float,
    warmup: WarmupBias,
    tuning: PrefilterTuning,
    t0_on: float = 0.0,
    missing: ArrayLike | None = None,
) -> PrefilterResult:
    """Run the pre-filter over a whole record ``z`` (n,) sampled every ``dt`` s from ``t0_on``.

    ``missing`` (n,): samples that are no measurement (:meth:`Prefilter.run`).
    """
    return Prefilter(warmup, tuning, dt, t0_on).run(z, missing)


def prefilter_from_fit(
    z: ArrayLike,
    dt: float,
    fit,  # noqa: ANN001 - ins.calibrate.WarmupFit of this axis
    model,  # noqa: ANN001 - ins.imu_model.ImuErrorModel
    sensor: str,
    axis: int,
    t0_on: float = 0.0,
    missing: ArrayLike | None = None,
) -> PrefilterResult:
    """Run the pre-filter on one axis with the bias model of its LM fit (eq. 1).

    The fit's time constant (``inf`` for an axis modelled as a constant) becomes a very
    long one, and its standard error of C2 the initial bias sigma (1e-3 when unknown,
    at least 1e-6); the noise tuning comes from ``model`` (:func:`tuning_from_error_model`).
    ``missing`` (n,): samples that are no measurement (:meth:`Prefilter.run`).
    """
    tau = float(fit.tau) if np.isfinite(fit.tau) and fit.tau > 0 else 1e12
    se = float(fit.se_c2)
    sigma_e0 = max(se, 1e-6) if np.isfinite(se) else 1e-3
    tuning = tuning_from_error_model(model, sensor, axis, dt, sigma_e0)
    warmup = WarmupBias(float(fit.c1), float(fit.c2), tau)
    return prefilter(z, dt, warmup, tuning, t0_on, missing)


def turn_segments(rate: ArrayLike, high: float, low: float) -> list[tuple[int, int]]:
    """Index ranges ``[i0, i1)`` of turns.

    A turn holds ``|rate| > high`` somewhere and ends where ``|rate|`` drops below ``low``.
    """
    a = np.abs(np.asarray(rate, dtype=float))
    segs: list[tuple[int, int]] = []
    k = 0
    n = a.size
    while k < n:
        if a[k] > high:
            i0 = k
            while i0 > 0 and a[i0 - 1] > low:
                i0 -= 1
            i1 = k
            while i1 < n and a[i1] > low:
                i1 += 1
            if segs and i0 <= segs[-1][1]:
                segs[-1] = (segs[-1][0], i1)
            else:
                segs.append((i0, i1))
            k = i1
        else:
            k += 1
    return segs


def segment_integrals(dt: float, rate: ArrayLike, segments: list[tuple[int, int]]) -> Array:
    """Integral of ``rate`` (rectangle rule, interval dt) over each segment."""
    r = np.asarray(rate, dtype=float)
    return np.array([r[i0:i1].sum() * dt for i0, i1 in segments])


def plot_prefilter_effect(
    path, t: ArrayLike, raw: ArrayLike, filtered: ArrayLike, turn_threshold_deg_s: float = 10.0
):
    """Paper Fig. 4: yaw rate and integrated yaw before and after compensation; writes ``path``.

    ``raw`` and ``filtered`` are yaw rates in rad/s, shape (n,), sampled at ``t`` (s).
    Each detected turn is labelled with its integrated angle (deg), raw and filtered.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ins.atomic import atomic_write

    t = np.asarray(t, dtype=float)
    raw_d = np.degrees(np.asarray(raw, dtype=float))
    fil_d = np.degrees(np.asarray(filtered, dtype=float))
    dt = float(np.median(np.diff(t)))
    segs = turn_segments(fil_d, turn_threshold_deg_s, 0.2 * turn_threshold_deg_s)
    fig = Figure(figsize=(9, 6))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(t, raw_d, lw=0.8, label="raw")
    ax1.plot(t, fil_d, lw=0.8, label="compensated")
    ax1.set_ylabel("yaw rate (deg/s)")
    ax1.legend(loc="upper right")
    ax2.plot(t, np.cumsum(raw_d) * dt, lw=0.8, label="raw")
    ax2.plot(t, np.cumsum(fil_d) * dt, lw=0.8, label="compensated")
    ax2.set_ylabel("integrated yaw (deg)")
    ax2.set_xlabel("time (s)")
    for (i0, i1), a_raw, a_fil in zip(
        segs, segment_integrals(dt, raw_d, segs), segment_integrals(dt, fil_d, segs), strict=True
    ):
        tm = t[(i0 + i1 - 1) // 2]
        label = f"{a_fil:.1f}\u00b0\n({a_raw:.1f}\u00b0)"
        ax1.annotate(label, (tm, fil_d[i0:i1].max()), fontsize=7, ha="center", va="bottom")
    ax2.legend(loc="upper left")
    fig.tight_layout()
    atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=120), mode="wb")
    return path

"""Bias warm-up calibration: Levenberg-Marquardt fit of ``e(t) = C1 (1 - exp(-t/tau)) + C2``.

Paper eq. 1: each sensor axis's bias drifts from ``C2`` at power-on towards ``C1 + C2``
with time constant ``tau``. The model is fitted to a static record per axis with
``scipy.optimize.least_squares(method="lm")`` in the parameters ``(C1, C2, ln tau)``
(``tau > 0`` by construction) from a variable-projection start: for a grid of ``tau`` the
linear parameters are solved exactly and the best ``tau`` starts LM.

Standard errors come from the Jacobian at the solution, ``cov = s^2 (J^T J)^-1`` with
``s^2`` the residual variance (``n - 3`` degrees of freedom), inflated by
``sqrt((1 + rho)/(1 - rho))`` when the residuals have a positive lag-1 autocorrelation
``rho`` (filtered sensor noise is not white). A record much shorter than ``tau`` only
sees the slope ``C1/tau``: ``C1`` and ``tau`` are then not separable and their standard
errors come out large (or infinite when ``J^T J`` is singular) rather than an error.

The sensor signal must be removed first: for accelerometers gravity, ``-C_bn g_n`` from the
alignment attitude; for gyros optionally the Earth rate ``C_bn omega_ie_n`` (needs yaw).
Roll and pitch from the same window absorb the mean horizontal accelerometer bias (it is
not observable at rest), so the compensation then removes the warm-up shape about it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from ins import attitude, earth

Array = NDArray[np.float64]


def warmup(t: ArrayLike, c1: float, c2: float, tau: float) -> Array:
    """Paper eq. 1, ``C1 (1 - exp(-t/tau)) + C2``; ``t`` (n,) s since power-on."""
    return c1 * -np.expm1(-np.asarray(t, dtype=float) / tau) + c2


@dataclass(frozen=True)
class WarmupFit:
    """One axis's fit: parameters, standard errors, residual rms and sample count.

    Units are those of the fitted signal (``tau`` in s). ``resolved`` is False when
    ``tau`` is not determined by the record (its standard error exceeds ``tau``).
    """

    c1: float
    c2: float
    tau: float
    se_c1: float
    se_c2: float
    se_tau: float
    rms: float
    n: int
    resolved: bool

    def __call__(self, t: ArrayLike) -> Array:
        """Modelled bias at ``t`` (s since power-on)."""
        return warmup(t, self.c1, self.c2, self.tau)


def _start(t: Array, e: Array) -> tuple[float, float, float]:
    """Variable projection on a tau grid: exact (C1, C2) per tau, the best tau."""
    span = max(float(t[-1] - t[0]), 1e-9)
    step = max(float(np.median(np.diff(t))) if len(t) > 1 else span, 1e-9)
    best = (np.inf, 0.0, float(np.mean(e)), span)
    for tau in np.geomspace(step, 30.0 * span, 80):
        basis = np.column_stack([-np.expm1(-t / tau), np.ones_like(t)])
        coef, *_ = np.linalg.lstsq(basis, e, rcond=None)
        rss = float(np.sum((basis @ coef - e) ** 2))
        if rss < best[0]:
            best = (rss, float(coef[0]), float(coef[1]), float(tau))
    return best[1], best[2], best[3]


def fit_warmup(t: ArrayLike, e: ArrayLike) -> WarmupFit:
    """Fit eq. 1 to one axis: ``t`` (n,) s since power-on, ``e`` (n,) the bias signal."""
    t = np.asarray(t, dtype=float).reshape(-1)
    e = np.asarray(e, dtype=float).reshape(-1)
    if len(t) != len(e):
        raise ValueError(f"warm-up fit: t has {len(t)} samples, e {len(e)}: expected equal")
    if len(t) < 4:
        raise ValueError(f"warm-up fit: {len(t)} samples: expected at least 4")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(e))):
        raise ValueError("warm-up fit: samples are not all finite")
    if np.any(np.diff(t) <= 0):
        raise ValueError("warm-up fit: time stamps must increase strictly")
    c1, c2, tau = _start(t, e)
    scale = max(float(np.std(e)), float(np.max(np.abs(e))), 1e-300)

    # On a record with no warm-up to see, the LM steps may try a ln tau so large that
    # exp overflows: tau = inf is the flat limit the model has there, so say nothing.
    def resid(p: Array) -> Array:
        with np.errstate(over="ignore"):
            return (warmup(t, p[0], p[1], np.exp(p[2])) - e) / scale

    def jac(p: Array) -> Array:
        with np.errstate(over="ignore"):
            tau_ = np.exp(p[2])
            x = np.exp(-t / tau_)
            return np.column_stack([1.0 - x, np.ones_like(t), -p[0] * x * t / tau_]) / scale

    p0 = np.array([c1, c2, np.log(tau)])
    sol = least_squares(resid, p0, jac=jac, method="lm", x_scale="jac")
    p = sol.x if np.all(np.isfinite(sol.x)) else p0
    r = resid(p) * scale
    dof = max(len(t) - 3, 1)
    s2 = float(np.sum(r**2)) / dof
    rho = float(np.sum(r[1:] * r[:-1]) / np.sum(r**2)) if np.any(r) else 0.0
    infl = np.sqrt((1 + rho) / (1 - rho)) if 0.0 < rho < 1.0 else 1.0
    cov = _covariance(jac(p) * scale, s2) * infl**2
    tau = float(np.exp(p[2]))
    se = np.sqrt(np.diag(cov))
    se_tau = float(tau * se[2])  # delta method from ln tau
    return WarmupFit(
        float(p[0]),
        float(p[1]),
        tau,
        float(se[0]),
        float(se[1]),
        se_tau,
        float(np.sqrt(np.mean(r**2))),
        len(t),
        bool(np.isfinite(se_tau) and se_tau < tau),
    )


def _covariance(j: Array, s2: float) -> Array:
    """``s2 (J^T J)^-1`` by SVD; parameters in a singular direction get infinite variance."""
    _, sv, vt = np.linalg.svd(j, full_matrices=False)
    ok = sv > 1e-12 * sv[0] if sv[0] > 0 else np.zeros_like(sv, dtype=bool)
    cov = (vt[ok].T / sv[ok] ** 2) @ vt[ok] * s2
    if not np.all(ok):
        bad = np.any(np.abs(vt[~ok]) > 1e-6, axis=0)
        cov[bad, bad] = np.inf
    return cov


@dataclass(frozen=True)
class BiasCompensation:
    """Three per-axis warm-up fits; ``t0`` (s) is the power-on time of the model's clock."""

    fits: tuple[WarmupFit, WarmupFit, WarmupFit]
    t0: float = 0.0

    def bias(self, t: ArrayLike) -> Array:
        """Modelled bias (n, 3) at stamps ``t`` (n,) s."""
        t = np.asarray(t, dtype=float) - self.t0
        return np.stack([f(t) for f in self.fits], axis=-1)

    def __call__(self, t: ArrayLike, x: ArrayLike) -> Array:
        """Subtract the modelled bias from samples ``x`` (n, 3) at stamps ``t`` (n,)."""
        return np.asarray(x, dtype=float) - self.bias(t)

    apply = __call__


@dataclass(frozen=True)
class ImuCalibration:
    """Gyro (rad/s) and accelerometer (m/s^2) warm-up compensations."""

    gyro: BiasCompensation
    accel: BiasCompensation

    def apply(self, t: ArrayLike, gyro: ArrayLike, accel: ArrayLike) -> tuple[Array, Array]:
        """Compensated ``(gyro, accel)``, each (n, 3), at stamps ``t`` (n,) s."""
        return self.gyro(t, gyro), self.accel(t, accel)


def constant_fit(e: ArrayLike) -> WarmupFit:
    """Model one axis as a constant bias: ``C1 = 0``, ``tau = inf``, ``C2`` = the mean."""
    e = np.asarray(e, dtype=float).reshape(-1)
    r = e - e.mean()
    rho = float(np.sum(r[1:] * r[:-1]) / np.sum(r**2)) if np.any(r) else 0.0
    infl = np.sqrt((1 + rho) / (1 - rho)) if 0.0 < rho < 1.0 else 1.0
    se = float(np.std(e, ddof=1) / np.sqrt(len(e)) * infl) if len(e) > 1 else np.inf
    rms = float(np.sqrt(np.mean(r**2)))
    return WarmupFit(0.0, float(e.mean()), np.inf, 0.0, se, np.inf, rms, len(e), False)


def fit_axes(
    t: ArrayLike, x: ArrayLike, t0: float | None = None, unresolved: str = "keep"
) -> BiasCompensation:
    """Fit eq. 1 to each column of ``x`` (n, 3) at stamps ``t`` (n,) s.

    ``t0`` is the power-on time (default ``t[0]``). ``unresolved="constant"`` replaces the
    fit of an axis whose ``tau`` is not resolved by the record by its mean (a constant
    bias), instead of extrapolating the fitted slope beyond the record (``"keep"``).
    """
    if unresolved not in ("keep", "constant"):
        raise ValueError(f"unresolved = {unresolved!r}: expected 'keep' or 'constant'")
    t = np.asarray(t, dtype=float).reshape(-1)
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"warm-up fit: samples have shape {x.shape}: expected (n, 3)")
    t0 = float(t[0]) if t0 is None else float(t0)
    fits = []
    for k in range(3):
        f = fit_warmup(t - t0, x[:, k])
        if unresolved == "constant" and not f.resolved:
            f = constant_fit(x[:, k])
        fits.append(f)
    return BiasCompensation(tuple(fits), t0)  # type: ignore[arg-type]


def calibrate_static(
    t: ArrayLike,
    gyro: ArrayLike,
    accel: ArrayLike,
    *,
    lat: float,
    roll: float,
    pitch: float,
    yaw: float | None = None,
    alt: float = 0.0,
    t0: float | None = None,
    remove_earth_rate: bool = True,
    unresolved: str = "keep",
) -> ImuCalibration:
    """Fit the warm-up of all six axes on a static record ``t`` (n,), ``gyro``/``accel`` (n, 3).

    Gravity ``-C_bn g_n(lat, alt)`` (from ``roll``, ``pitch``, rad) is removed from the
    accelerometers; the Earth rate ``C_bn omega_ie_n`` from the gyros when
    ``remove_earth_rate`` and ``yaw`` is given (otherwise the 15 deg/h stays in the fit).
    ``t0`` and ``unresolved`` as for :func:`fit_axes`.
    """
    c_bn = attitude.dcm_from_euler(roll, pitch, 0.0 if yaw is None else yaw).T
    f0 = -c_bn @ earth.gravity_n(lat, alt)
    w0 = c_bn @ earth.omega_ie_n(lat) if (remove_earth_rate and yaw is not None) else np.zeros(3)
    gyro = np.asarray(gyro, dtype=float) - w0
    accel = np.asarray(accel, dtype=float) - f0
    return ImuCalibration(fit_axes(t, gyro, t0, unresolved), fit_axes(t, accel, t0, unresolved))

"""Automatic standstill detection from the IMU samples alone (no truth, no odometer).

A sliding-window variance test. At rest each sample of each axis is the constant signal
(gravity, Earth rate, bias) plus white noise of known standard deviation ``sigma``
(``N / sqrt(dt)`` for a white-noise density N, from :class:`ins.imu_model.ImuErrorModel`).
Over a window of W samples the statistic

    T = sum over the 6 axes of (W - 1) s_axis^2 / sigma_axis^2,

``s^2`` the sample variance, is chi-square with ``6 (W - 1)`` degrees of freedom, so the
threshold ``chi2.ppf(1 - p_false_alarm, 6 (W - 1))`` misses a true standstill with
probability ``p_false_alarm``. The constant bias drops out of a variance, so the test
works before any bias is known. A moving car shakes (engine, road, tyres) and its
variance rises far above the noise; a car gliding perfectly smoothly would pass the
variance test, so a second test requires the mean specific force to be gravity within
its noise and bias: ``| |mean f| - g | < k (sigma_a / sqrt(W) + sigma_ba)``. Being a
magnitude test it catches vertical and hard horizontal accelerations only (a horizontal
``a`` changes ``|f|`` by ``a^2 / 2g``).

A sample is stationary when the window centred on it passes both tests; runs shorter
than ``min_duration_s`` are dropped. See also I. Skog et al., "Zero-velocity detection -
an algorithm evaluation", IEEE TBME 57(11), 2010 (the variance detector is their
MV test; the GLRT needs the bias-free rate and is not used here).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.stats import chi2

from ins import earth
from ins.imu_model import ImuErrorModel

Array = NDArray[np.float64]


def _triple(v: tuple[float, ...]) -> tuple[float, float, float]:
    if len(v) != 3:
        raise ValueError(f"expected 3 values (x, y, z), got {v!r}")
    return (v[0], v[1], v[2])


@dataclass(frozen=True)
class StandstillDetector:
    """Variance and gravity test over a window of ``window_s`` seconds.

    Per-sample noise ``sigma_gyro`` (3,) rad/s and ``sigma_accel`` (3,) m/s^2,
    accelerometer bias ``sigma_accel_bias`` (3,) m/s^2.
    """

    sigma_gyro: tuple[float, float, float]
    sigma_accel: tuple[float, float, float]
    sigma_accel_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    window_s: float = 1.0
    p_false_alarm: float = 1e-3
    margin: float = 1.0  #: threshold multiplier (> 1 tolerates vibration at rest)
    mean_k: float = 4.0  #: sigmas allowed on the mean specific-force magnitude
    min_duration_s: float = 1.0
    #: windows per block of running sums (:meth:`statistic`)
    BLOCK: ClassVar[int] = 4096

    def __post_init__(self) -> None:
        for name in ("sigma_gyro", "sigma_accel"):
            v = np.asarray(getattr(self, name), float)
            if v.shape != (3,) or np.any(~(v > 0)):
                raise ValueError(
                    f"StandstillDetector.{name} = {getattr(self, name)!r}: expected 3 numbers > 0"
                )
        if not (self.window_s > 0 and 0 < self.p_false_alarm < 1 and self.margin > 0):
            raise ValueError(
                f"StandstillDetector: window_s = {self.window_s}, p_false_alarm = "
                f"{self.p_false_alarm}, margin = {self.margin}: expected window_s > 0, "
                "0 < p_false_alarm < 1, margin > 0"
            )

    @classmethod
    def from_error_model(
        cls, model: ImuErrorModel, dt: float, floor: tuple[float, float] = (1e-4, 1e-3), **kw
    ) -> StandstillDetector:
        """Per-sample sigmas ``N / sqrt(dt)`` from the model's white-noise densities.

        ``floor`` (rad/s, m/s^2) is the least per-sample noise assumed: the sway of a parked
        car, for an error model without noise (an ideal IMU).
        """
        if not dt > 0:
            raise ValueError(f"dt = {dt!r}: expected a number > 0")
        sg = tuple(
            max(float(v) / np.sqrt(dt), floor[0]) for v in model.gyro_noise_density_rad_s_rthz
        )
        sa = tuple(
            max(float(v) / np.sqrt(dt), floor[1]) for v in model.accel_noise_density_m_s2_rthz
        )
        sba = tuple(
            float(np.hypot(a, b))
            for a, b in zip(model.accel_bias_turn_on_m_s2, model.accel_bias_drift_m_s2, strict=True)
        )
        return cls(_triple(sg), _triple(sa), _triple(sba), **kw)

    def window(self, dt: float) -> int:
        """Window length in samples (>= 3)."""
        return max(3, int(round(self.window_s / dt)))

    def statistic(
        self, gyro: ArrayLike, accel: ArrayLike, dt: float, missing: ArrayLike | None = None
    ) -> tuple[Array, Array]:
        """``(T, mean |f| - g)`` of the window centred on every sample, shape (n,) each.

        Samples whose window does not fit in the record get NaN. ``missing`` (n,) bool marks
        samples that are no measurement (put back for dropped ones, ``ins.io.bridge_gaps``):
        each window's sums then run over its real samples only (:meth:`counts` of them), and
        a window with fewer than half its samples real gets NaN.
        """
        return self._statistic(gyro, accel, dt, missing)[:2]

    def counts(self, dt: float, missing: ArrayLike) -> Array:
        """Real samples (n,) in the window centred on every sample (NaN off the record)."""
        m = np.asarray(missing, bool)
        w = self.window(dt)
        out = np.full(m.size, np.nan)
        if m.size >= w:
            c = np.r_[0.0, np.cumsum(~m)]
            out[w // 2 : w // 2 + m.size - w + 1] = c[w:] - c[:-w]
        return out

    def _statistic(
        self, gyro: ArrayLike, accel: ArrayLike, dt: float, missing: ArrayLike | None
    ) -> tuple[Array, Array, Array]:
        """``(T, dev, counts)``: :meth:`statistic` and each window's real samples."""
        x = np.column_stack([np.asarray(gyro, float), np.asarray(accel, float)])
        sig = np.r_[self.sigma_gyro, self.sigma_accel]
        n = x.shape[0]
        w = self.window(dt)
        miss = np.zeros(n, bool) if missing is None else np.asarray(missing, bool).reshape(n)
        cnt = self.counts(dt, miss)
        T = np.full(n, np.nan)
        dev = np.full(n, np.nan)
        if n < w:
            return T, dev, cnt
        # Running sums differenced over a window, block by block: a difference of running
        # sums is exact only to the rounding of the sums, so over the whole record one huge
        # (corrupt) sample would spoil every window of the log. Each block of windows has
        # its own sums, centred on its own mean: such a sample spoils its block only (its
        # windows get NaN, and detect() calls them moving). A missing sample has weight 0.
        r = np.logical_not(miss).astype(float)[:, None]
        n_win = n - w + 1
        stat = np.empty(n_win)
        fmean = np.empty((n_win, 3))
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            for a in range(0, n_win, self.BLOCK):
                b = min(a + self.BLOCK, n_win)
                xs, rs = x[a : b + w - 1], r[a : b + w - 1]
                # centred on the block's real mean for a stable running variance
                z = (xs - np.sum(xs * rs, axis=0) / max(rs.sum(), 1.0)) / sig * rs
                c0 = np.r_[0.0, np.cumsum(rs[:, 0])]
                c1 = np.vstack([np.zeros(6), np.cumsum(z, axis=0)])
                c2 = np.vstack([np.zeros(6), np.cumsum(z * z, axis=0)])
                cf = np.vstack([np.zeros(3), np.cumsum(xs[:, 3:] * rs, axis=0)])
                s0 = (c0[w:] - c0[:-w])[:, None]
                # sum over axes of (N - 1) s^2 / sigma^2 over the window's N real samples
                stat[a:b] = np.sum((c2[w:] - c2[:-w]) - (c1[w:] - c1[:-w]) ** 2 / s0, axis=1)
                fmean[a:b] = (cf[w:] - cf[:-w]) / s0
            h = w // 2
            few = cnt[h : h + n_win] < 0.5 * w  # too little evidence: no standstill
            T[h : h + n_win] = np.where(few, np.nan, stat)
            dev[h : h + n_win] = np.where(few, np.nan, np.linalg.norm(fmean, axis=1) - earth.G0)
        return T, dev, cnt

    def detect(
        self,
        gyro: ArrayLike,
        accel: ArrayLike,
        dt: float,
        g: float | None = None,
        missing: ArrayLike | None = None,
    ) -> Array:
        """Boolean standstill mask (n,) of samples ``gyro``, ``accel`` (n, 3) every ``dt`` s.

        ``g`` (m/s^2) is the local gravity magnitude (default: standard gravity; the test
        tolerance covers the difference below 0.03 m/s^2 only when the bias sigma does).
        ``missing`` (n,) marks samples that are no measurement (:meth:`statistic`): each
        window is tested on its real samples, at the threshold of their number.
        """
        T, dev, cnt = self._statistic(gyro, accel, dt, missing)
        if g is not None:
            dev = dev + earth.G0 - g
        w = np.maximum(np.nan_to_num(cnt, nan=2.0), 2.0)  # real samples a window
        # a window holds one of few sample counts: the quantile once per count, not per sample
        counts, which = np.unique(w, return_inverse=True)
        thr = (chi2.ppf(1.0 - self.p_false_alarm, 6 * (counts - 1)) * self.margin)[which]
        tol = self.mean_k * (
            np.linalg.norm(self.sigma_accel) / np.sqrt(w) + np.linalg.norm(self.sigma_accel_bias)
        )
        with np.errstate(invalid="ignore"):
            mask = (T < thr) & (np.abs(dev) < tol)
        return drop_short_runs(mask, max(1, int(round(self.min_duration_s / dt))))


def drop_short_runs(mask: ArrayLike, min_len: int) -> Array:
    """``mask`` (n,) with True runs shorter than ``min_len`` samples set False."""
    m = np.asarray(mask, dtype=bool).copy()
    edges = np.diff(np.r_[0, m.astype(np.int8), 0])
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    for a, b in zip(starts, ends, strict=True):
        if b - a < min_len:
            m[a:b] = False
    return m


def runs(mask: ArrayLike) -> list[tuple[int, int]]:
    """Index ranges ``[a, b)`` of the True runs of ``mask``."""
    edges = np.diff(np.r_[0, np.asarray(mask, dtype=bool).astype(np.int8), 0])
    return list(
        zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True)
    )

"""GNSS position emitter: fixes of the antenna from the truth, with their own error model.

Per fix at ``T_j = j / rate_hz`` (on the physics-rate truth): the antenna point is the IMU
site plus ``C_nb lever_b``; its NED error is white noise ``sigma_white_m`` plus a
first-order Gauss-Markov (``sigma_corr_m`` steady state, ``corr_time_s``: multipath and
atmosphere), per axis N, E, D; fixes inside an outage ``[start, end)`` are not emitted.
The error is added in local metres and mapped to lat/lon/alt with the radii at the fix.
Streams: ``stream(seed, "gnss", "white")`` and ``stream(seed, "gnss", "corr")``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from bench.config import ConfigError, check_lever, param
from bench.rng import stream
from ins import attitude, earth

Array = NDArray[np.float64]


@dataclass(frozen=True)
class GnssConfig:
    """A stand-alone GNSS receiver (code solution)."""

    rate_hz: float = param(1.0, "fix rate", unit="Hz", gt=0.0, le=100.0)
    sigma_white_m: tuple[float, float, float] = param(
        (1.0, 1.0, 2.0), "white noise N, E, D", unit="m"
    )
    sigma_corr_m: tuple[float, float, float] = param(
        (1.0, 1.0, 2.0), "correlated (Gauss-Markov) error N, E, D, steady state", unit="m"
    )
    corr_time_s: float = param(60.0, "correlation time of the correlated error", unit="s", gt=0.0)
    lever_b: tuple[float, float, float] = param(
        (0.0, 0.0, -0.9), "IMU to antenna, body FRD (models/car.xml: roof above the IMU)", unit="m"
    )
    outages: tuple[tuple[float, float], ...] = param((), "outage intervals [start, end) in s")

    def validate(self) -> None:
        """Check the sigmas and the outage intervals."""
        for key in ("sigma_white_m", "sigma_corr_m"):
            v = getattr(self, key)
            if len(v) != 3 or any(not (x >= 0) for x in v):
                raise ConfigError(f"gnss.{key}", v, "3 numbers >= 0 (N, E, D)")
        if any(not x > 0 for x in self.sigma_total_m):
            # The fixes' R would be singular, and their gnss.csv would not read back.
            raise ConfigError(
                "gnss.sigma_white_m", list(self.sigma_white_m), "a sigma > 0 on every axis with "
                f"sigma_corr_m = {list(self.sigma_corr_m)} (a near-perfect receiver: 1e-3)",
            )  # fmt: skip
        for iv in self.outages:
            if len(iv) != 2 or not iv[0] < iv[1]:
                raise ConfigError("gnss.outages", iv, "pairs [start, end) with start < end")
        check_lever("gnss.lever_b", self.lever_b)

    @property
    def sigma_total_m(self) -> Array:
        """1-sigma per axis of a fix, white and correlated combined, m (3,)."""
        return np.hypot(self.sigma_white_m, self.sigma_corr_m)


@dataclass(frozen=True)
class GnssFixes:
    """Fixes: ``t`` (m,) s, ``lla`` (m, 3) rad, rad, m, ``error_ned_m`` (m, 3) (the truth of it)."""

    t: Array
    lla: Array
    error_ned_m: Array
    sigma_m: Array  #: (3,) the 1-sigma the filter should assume
    lever_b: tuple[float, float, float]


def gnss_fixes(
    t: ArrayLike, lla: ArrayLike, q_nb: ArrayLike, config: GnssConfig, seed: int
) -> GnssFixes:
    """Emit fixes from physics-rate truth ``t`` (N,) s, site ``lla`` (N, 3), ``q_nb`` (N, 4)."""
    config.validate()
    t = np.asarray(t, float)
    lla = np.asarray(lla, float)
    q = np.asarray(q_nb, float)
    if lla.shape != (t.size, 3) or q.shape != (t.size, 4):
        raise ValueError(
            f"truth: t {t.shape}, lla {lla.shape}, q_nb {q.shape}: expected (N,), (N, 3), (N, 4)"
        )
    period = 1.0 / config.rate_hz
    j = np.arange(0, int(np.floor((t[-1] - t[0]) / period + 1e-9)) + 1)
    stamps = t[0] + j * period
    k = np.clip(
        np.round((stamps - t[0]) / float(np.median(np.diff(t)))).astype(np.int64), 0, t.size - 1
    )
    # Correlated error: exact discrete Gauss-Markov at the fix rate, started in steady state.
    phi = np.exp(-period / config.corr_time_s)
    sc = np.asarray(config.sigma_corr_m, float)
    drive = stream(seed, "gnss", "corr").normal(0.0, 1.0, (stamps.size, 3))
    corr = np.empty((stamps.size, 3))
    if stamps.size:
        corr[0] = sc * drive[0]
        corr[1:] = (
            lfilter(
                [np.sqrt(1.0 - phi * phi)],
                [1.0, -phi],
                drive[1:],
                axis=0,
                zi=(phi * drive[0])[None, :],
            )[0]
            * sc
        )
    white = stream(seed, "gnss", "white").normal(0.0, 1.0, (stamps.size, 3)) * np.asarray(
        config.sigma_white_m
    )
    err = corr + white
    lever_n = attitude.quat_rotate(q[k], np.asarray(config.lever_b, float))
    out = earth.lla_from_ned(lla[k, 0], lla[k, 1], lla[k, 2], lever_n + err)
    keep = np.ones(stamps.size, bool)
    for a, b in config.outages:
        keep &= ~((stamps >= a) & (stamps < b))
    return GnssFixes(
        stamps[keep], out[keep], err[keep], config.sigma_total_m, tuple(config.lever_b)
    )


def emit(truth, seed: int, config: GnssConfig | None = None):
    """GNSS fixes of a :class:`bench.truth.Truth` as :class:`ins.aids.GnssData`.

    The data name their correlated error as the receiver's model does (its sigma and
    correlation time), which the filter then estimates.
    """
    from ins.aids import GnssData

    cfg = GnssConfig() if config is None else config
    f = gnss_fixes(truth.t, truth.lla, truth.q_nb, cfg, seed)
    return GnssData(
        f.t, f.lla, f.sigma_m, f.lever_b,
        corr_sigma_m=tuple(map(float, cfg.sigma_corr_m)), corr_time_s=float(cfg.corr_time_s),
    )  # fmt: skip


def mark_passes(
    t: ArrayLike, pos_n: ArrayLike, radius_m: float = 0.5, t_from: float = 0.0
) -> Array:
    """Return the times (k,) s at which the IMU passes closest to the start mark (NED origin).

    One time per pass: the closest sample of each run of samples within ``radius_m``
    (horizontal) after ``t_from``. A car parked on the mark gives one pass per standstill.
    """
    t = np.asarray(t, float)
    d = np.hypot(*np.asarray(pos_n, float)[:, :2].T)
    inside = (d < radius_m) & (t >= t_from)
    edges = np.diff(np.r_[0, inside.astype(np.int8), 0])
    runs = zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True)
    return t[np.array([a + int(np.argmin(d[a:b])) for a, b in runs], dtype=np.int64)]


def emit_mark(truth, t_from: float, radius_m: float = 0.5, sigma_m=(0.1, 0.1, 0.05)):
    """Start-mark passes of a :class:`bench.truth.Truth` as :class:`ins.aids.MarkData`.

    The fix is the mark itself at the IMU height of the start (``truth.lla[0]``); the miss
    distance of a pass (< ``radius_m``) is part of its error, covered by ``sigma_m``.
    """
    from ins.aids import MarkData

    t = mark_passes(truth.t, truth.pos_n, radius_m, t_from)
    lla = np.array([truth.site_lla[0], truth.site_lla[1], truth.lla[0, 2]])
    return MarkData(t, lla, sigma_m)

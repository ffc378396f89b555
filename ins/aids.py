"""Aid sets by name, and the wiring that runs the navigation filter on a whole log.

An aid set is ``none`` or names joined by ``+`` (``zupt+nhc+odo``):

=======  ===============================================================================
paper    the paper's "velocity measurements": ZUPT velocity updates (H = [0 I 0], z = 0)
         while the car stands still (standstills found by :mod:`ins.detect`); no ZARU
zupt     ZUPT and ZARU (zero angular rate: observes the gyro biases) at standstills
nhc      non-holonomic constraints (zero lateral and vertical velocity at the rear axle)
         at every sample that is not a standstill update
odo      rear-wheel odometer forward speed, at its own epochs
gnss     GNSS position fixes, at their epochs (outages are simply missing epochs)
mark     the surveyed start mark, each time the car passes it
=======  ===============================================================================

Measurements at times that are not IMU stamps are applied at the nearest sample if it is
within half a sample interval (else dropped); a 20 Hz odometer on a 20 Hz IMU lands on
every sample. :func:`run_nav` returns a :class:`NavResult` with the corrected trajectory,
the filter's 1-sigma of every state, the innovation log, and writers for
``nav_sigma.csv`` and ``innovations.csv``.
"""

from __future__ import annotations

import csv
import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.stats import chi2, norm

from ins import earth
from ins import errorstate as es
from ins.atomic import atomic_write
from ins.attitude import euler_from_quat
from ins.consider import GNSS_ERR
from ins.detect import StandstillDetector, runs
from ins.imu_model import ImuErrorModel
from ins.io import read_table, read_text
from ins.measurements import TYPE_COMPONENTS, TYPE_NAMES, TYPE_UNITS, Schedule
from ins.strapdown import KINDS, NavSolution

Array = NDArray[np.float64]

AIDS = ("paper", "zupt", "nhc", "odo", "gnss", "mark")
#: the odometer's noise models (AidConfig.odo_noise)
ODO_NOISE = ("white", "ticks")


def parse_aids(text: str) -> frozenset[str]:
    """Parse an aid set, "none" or ``a+b+c``; errors name unknown aids."""
    if not isinstance(text, str) or not text.strip():
        raise ValueError(
            f"aids = {text!r}: expected none or names joined by '+' from {', '.join(AIDS)}"
        )
    names = [p.strip().lower() for p in text.split("+")]
    if names == ["none"]:
        return frozenset()
    unknown = [p for p in names if p not in AIDS]
    if unknown:
        raise ValueError(
            f"aids = {text!r}: unknown aid{'s' if len(unknown) > 1 else ''} "
            f"{', '.join(repr(u) for u in unknown)}; "
            f"expected none or a '+'-list of {', '.join(AIDS)}"
        )
    twice = sorted({p for p in names if names.count(p) > 1})
    if twice:
        raise ValueError(
            f"aids = {text!r}: {', '.join(repr(t) for t in twice)} named twice; "
            f"expected each aid once"
        )
    return frozenset(names)


#: scale-factor names of :func:`parse_scale_factors` and their consider indices
#: (ins.consider.N_CONSIDER): gyro x, y, z, accelerometer x, y, z
SCALE_FACTORS = {"gx": 1, "gy": 2, "gz": 3, "ax": 10, "ay": 11, "az": 12}


#: aid-model parameter names of :func:`parse_aid_params` and their consider indices: the
#: NHC point's forward position and slip coefficient, the odometer point's lateral position
#: and turn coefficient (ins.consider.NHC_POINT, NHC_SLIP, ODO_POINT, ODO_TURN)
AID_PARAMS = {"nhc_x": 19, "nhc_slip": 20, "odo_y": 21, "odo_turn": 22}


#: :attr:`AidConfig.second_order` choices and their weights of the second-order mean and
#: variance: ``off`` the linear model; ``mean`` takes the expected value out of the
#: innovation (on triangle-3-stops, paper, zupt+nhc+odo, 30 seeds: velocity NEES in the
#: 95 % band on 0.62 of the epochs against 0.55, odometer NIS unchanged); ``full`` also
#: adds its variance to R as Gelb's truncated second-order filter does (0.66, but the
#: odometer NIS falls to 0.68 of 1: the term is a slowly varying error, not white);
#: ``arc`` takes the velocity error across the track as a turn of the velocity, not a step
#: off it (ins.measurements.body_velocity_second_order, ``arc_w``): the estimate then
#: keeps the speed where a heading error turned the velocity with it, and leaves the
#: additive error its arc's mean (results/findings.md, "The second order's arc").
SECOND_ORDER = {
    "off": (0.0, 0.0, 0.0), "mean": (1.0, 0.0, 0.0), "full": (1.0, 1.0, 0.0),
    "arc": (1.0, 0.0, 1.0),
}  # fmt: skip


def second_order_weights(text: str, key: str = "second_order") -> Array:
    """Weights (3,) of the second-order mean, variance and arc for a :data:`SECOND_ORDER` name."""
    if text not in SECOND_ORDER:
        raise ValueError(f"{key} = {text!r}: expected one of {', '.join(SECOND_ORDER)}")
    return np.array(SECOND_ORDER[text], float)


def _parse_names(text: str, key: str, table: dict[str, int]) -> list[int]:
    names = [p.strip().lower() for p in str(text).split("+")]
    if names == ["none"]:
        return []
    unknown = [p for p in names if p not in table]
    if unknown or len(set(names)) != len(names):
        raise ValueError(
            f"{key} = {text!r}: expected none or a '+'-list of distinct {', '.join(table)}"
        )
    return [table[p] for p in names]


def parse_scale_factors(text: str) -> list[int]:
    """Consider indices of ``none`` or a '+'-list of :data:`SCALE_FACTORS` names."""
    return _parse_names(text, "estimate_scale_factors", SCALE_FACTORS)


def parse_aid_params(text: str) -> list[int]:
    """Consider indices of ``none`` or a '+'-list of :data:`AID_PARAMS` names."""
    return _parse_names(text, "estimate_aid_params", AID_PARAMS)


@dataclass(frozen=True)
class AidConfig:
    """Measurement noise and geometry of the aids that the IMU error model does not give."""

    #: velocity of a standing car (suspension sway), m/s, 1 sigma of one ZUPT. The default
    #: is loose, for a ZUPT at every sample of an unknown vehicle; the bench car stands to
    #: 0.035 mm/s once settled and 0.15 mm/s more at a stop's first ZUPT (its settings,
    #: every 0.4 s with the settling term below, are in bench.trial.aiding_data)
    zupt_sigma_m_s: float = 0.0015
    #: time between ZUPT updates at a standstill, s (0: every sample; the ZARU has its own,
    #: ``zaru_interval_s``). A tight ZUPT at every sample tests one step of the velocity
    #: integration, and the three-sample rule of point samples (ins.strapdown) carries only
    #: 0.63 of a white sample's variance into one step, correlated with the next two; a few
    #: samples apart the updates see nearly the white-noise growth the filter models.
    zupt_interval_s: float = 0.0
    #: the car settling on its springs after it stops: the ZUPT sigma is ``sqrt(zupt_sigma^2
    #: + (zupt_settle_sigma_m_s exp(-age / zupt_settle_tau_s))^2)``, ``age`` the time since the
    #: detected standstill began (a standstill under way at the log's first sample is taken as
    #: settled). 0: off, the constant ``zupt_sigma_m_s``. The bench car moves by 0.2 mm/s rms
    #: where the detector first fires, 0.14 mm/s half a second later and 0.05 mm/s once
    #: settled (results/findings.md, "The ZUPT sigma of a settling car")
    zupt_settle_sigma_m_s: float = 0.0
    zupt_settle_tau_s: float = 0.4  #: its decay time, s (> 0 where the settling sigma is on)
    #: time between ZARU updates at a standstill, s (0: every sample). Neighbouring gyro
    #: samples are correlated (the low-pass, a held A/D code), and a ZARU at every sample
    #: counts the same noise several times as independent information on the gyro bias.
    zaru_interval_s: float = 0.0
    #: window, s, over which the accelerometer samples' own variance (per axis, centred)
    #: sets the accelerometer white noise at a standstill, as a density
    #: (:func:`rest_accel_noise`), never above the error model's (0: the model's
    #: throughout). An A/D whose input noise is below one count holds one code at rest and
    #: has no noise there (the paper's x accelerometer on some seeds); the floor is 1 % of
    #: the model's variance.
    rest_noise_window_s: float = 0.0
    zaru_extra_rad_s: float = 1e-4  #: added in quadrature to the gyro sample noise: sway
    #: lateral, vertical velocity of the NHC point, m/s: applied at every sample, the white
    #: equivalent of its error (the bench car's rear contact, slip not modelled: 0.034 and
    #: 0.044 m/s, bench.odometer.constraint_stats, nhc_*_white_m_s); applied every
    #: ``nhc_interval_s``, longer than the error is correlated, its rms (the bench's
    #: settings are in bench.trial.aiding_data)
    nhc_sigma_m_s: tuple[float, float] = (0.035, 0.045)
    #: growth of those sigmas with the forward speed, (m/s) per (m/s): road-induced bounce
    #: grows with speed (the bench car's vertical error: 0.009 m/s rms below 0.5 m/s, 0.026
    #: at 3-4 m/s). The sigma is ``nhc_sigma_m_s + nhc_sigma_per_speed |v_x|`` (0 = constant)
    nhc_sigma_per_speed: tuple[float, float] = (0.0, 0.0)
    #: growth of those sigmas with the body's roll rate (lateral) and pitch rate (vertical),
    #: m/s per rad/s, i.e. m: the body rolls and pitches on its springs about a point that is
    #: not the NHC point, which then moves over its contact by about that distance times the
    #: rate. Added in quadrature: ``sqrt((nhc_sigma_m_s + nhc_sigma_per_speed |v_x|)^2 +
    #: (nhc_sigma_per_rate omega)^2)`` with the filter's bias-free rate (0 = off)
    nhc_sigma_per_rate: tuple[float, float] = (0.0, 0.0)
    #: lateral tyre slip of the NHC point per lateral acceleration, s: its expected lateral
    #: velocity is ``nhc_slip_s * omega_z * v_x`` (the bench car: -0.011 s; 0 = off, the
    #: slip is then part of the lateral sigma above)
    nhc_slip_s: float = 0.0
    nhc_lever_b: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: IMU to rear-axle centre, m
    #: lateral NHC sigma where the wheels stand but no standstill is detected, m/s (0: the
    #: moving sigma there too). Needs the odometer: its zero readings amid ``odo_zero_run``
    #: of them say the wheels stand, before the detector's window calls a stop and after it
    #: ends one while the car has not yet moved. A wheel that stands does not slip, and the
    #: moving sigma's IMU errors (scale factors times the turn, vibration) are gone; what is
    #: left is the body rocking on its springs (the bench car at the IMU, seeds 1-10: 1.1
    #: mm/s rms across in the first half second after a stop, 0.26 mm/s in the next).
    nhc_stopped_sigma_m_s: float = 0.0
    #: time between NHC updates, s (0: every sample; off a standstill where the aid set has a
    #: ZUPT, which measures the whole velocity there; at every sample without one). Bounce
    #: and slip are correlated over 0.1-0.15 s: applied every sample their sigma must be the white
    #: equivalent and the NIS comes out small; applied farther apart than that, the updates
    #: are nearly independent and the sigma is the error's own rms.
    nhc_interval_s: float = 0.0
    gate_p: float = 0.0  #: reject an update whose NIS has tail probability < gate_p (0: off)
    detector_window_s: float = 1.0
    detector_margin: float = 1.0
    hold_sigma: tuple[float, float] = (0.05, 0.05)  #: flatness of the held vertical channel
    #: odometer speeds are means over the sample interval (predicted by the mean of the
    #: interval's end speeds), as :mod:`bench.odometer` makes them.
    odo_interval_mean: bool = True
    #: longitudinal slip of the driven wheels per forward acceleration, s: the odometer
    #: reads ``v_x + odo_slip_s * a_x`` (the bench car: 0.0029 s; 0 = off)
    odo_slip_s: float = 0.0
    #: with a ZUPT in the aid set, a zero odometer reading is left out where it is the middle
    #: of this many zero readings in a row (odd; 1: every zero reading; 0: none left out),
    #: and at a detected standstill always (without a ZUPT all stay). A wheel that
    #: crosses no tick boundary for that long creeps or stands: the reading's error is that
    #: creep (mostly zero), not the tick quantisation its sigma describes (NIS 0.01-0.1 at
    #: the stops' edges, where the detector's centred window still sees the motion).
    odo_zero_run: int = 3
    #: the odometer speeds' noise model (ODO_NOISE): ``white``, ``sigma`` as white noise;
    #: ``ticks``, the tick rounding as what it is, a difference of two roundings that the
    #: readings share with their neighbours (``OdometerData.tick_sigma_m``; estimated,
    #: ins.consider.ODO_TICK), and the rolling error below as a Gauss-Markov error instead
    #: of white; what ``sigma`` holds beyond both stays white.
    odo_noise: str = "white"
    #: with ``odo_noise = "ticks"``: the wheels' speed less the car's beyond the slip (the
    #: tyres' rolling radius changes with the load), a first-order Gauss-Markov error of
    #: 1-sigma ``a + b |v_x|`` (m/s and per m/s) and correlation time ``odo_roll_tau_s``
    #: (0: none; ins.consider.ODO_ROLL)
    odo_roll_sigma: tuple[float, float] = (0.0, 0.0)
    odo_roll_tau_s: float = 0.0
    #: group delay of the IMU samples behind the aiding sensors, s (an anti-alias filter:
    #: the paper's 2nd-order 5 Hz Butterworth delays by sqrt(2)/(2 pi 5 Hz) = 45 ms); the
    #: odometer and GNSS measurements are applied this much later to meet the INS.
    imu_delay_s: float = 0.0
    #: scale-factor errors the filter estimates instead of only considering them
    #: (:func:`parse_scale_factors`: ``none`` or e.g. ``gz+ax+ay``, the ones a car's turns
    #: and stops observe; ins.consider)
    estimate_scale_factors: str = "none"
    #: aid-model parameters the filter estimates (:func:`parse_aid_params`: ``none`` or e.g.
    #: ``nhc_x+nhc_slip``): the effective NHC point is no fixed mark on the car, and a
    #: turn-shaped error of its lateral velocity, read through the gyro z scale factor, is a
    #: heading error (ins.consider, "Aid-model parameters"). One not estimated is taken as
    #: exact. Their priors, 1 sigma: the NHC point's forward position (m) and slip
    #: coefficient (s, on ``nhc_slip_s``), the odometer point's lateral position (m) and its
    #: turn coefficient (s: it reads ``v_x + c omega_z v_x``).
    estimate_aid_params: str = "none"
    nhc_param_sigma: tuple[float, float] = (0.03, 0.005)
    odo_param_sigma: tuple[float, float] = (0.003, 0.01)
    #: the NHC's and the odometer's second-order terms in the velocity and attitude errors
    #: (ins.measurements.body_velocity_second_order; SECOND_ORDER): a heading error psi
    #: shortens the forward speed along the estimated track by v (1 - cos psi).
    second_order: str = "mean"

    #: numeric fields that may be negative (slip coefficients, a lever arm)
    _SIGNED = frozenset({"nhc_slip_s", "odo_slip_s", "nhc_lever_b"})

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(f.default, (str, bool)):  # names are checked where they are parsed
                if not isinstance(v, type(f.default)):
                    raise ValueError(f"{f.name} = {v!r}: expected a {type(f.default).__name__}")
                continue
            nums = v if isinstance(v, tuple) else (v,)
            if isinstance(f.default, tuple) and len(nums) != len(f.default):
                raise ValueError(f"{f.name} = {v!r}: expected {len(f.default)} numbers")
            ok = all(isinstance(x, numbers.Real) and not isinstance(x, bool) for x in nums)
            if not ok or not all(math.isfinite(x) for x in nums):
                raise ValueError(f"{f.name} = {v!r}: expected finite numbers")
            if f.name not in self._SIGNED and any(x < 0 for x in nums):
                raise ValueError(f"{f.name} = {v!r}: expected numbers >= 0")
        if self.zupt_settle_sigma_m_s > 0.0 and not self.zupt_settle_tau_s > 0.0:
            raise ValueError(
                f"zupt_settle_tau_s = {self.zupt_settle_tau_s!r}: expected a decay time > 0 "
                "with zupt_settle_sigma_m_s > 0"
            )


#: The :class:`AidConfig` fields that a log's ``vehicle`` block carries (``imu.json``; the
#: NHC lever arm besides, as ``nhc_lever_b_m``). A trial writes them, so that its log is
#: navigated again as the trial navigated it: by ``insbench nav``, or by
#: :func:`aid_config_from_vehicle` in a script.
VEHICLE_KEYS = (
    "zupt_sigma_m_s", "zupt_interval_s", "zupt_settle_sigma_m_s", "zupt_settle_tau_s",
    "detector_window_s", "zaru_interval_s", "rest_noise_window_s",
    "nhc_sigma_m_s",
    "nhc_sigma_per_speed", "nhc_sigma_per_rate", "nhc_interval_s", "nhc_stopped_sigma_m_s",
    "nhc_slip_s",
    "odo_slip_s", "estimate_scale_factors", "estimate_aid_params", "nhc_param_sigma",
    "odo_param_sigma", "second_order", "odo_noise", "odo_roll_sigma", "odo_roll_tau_s",
)  # fmt: skip


def vehicle_block(config: AidConfig) -> dict[str, Any]:
    """Return the ``vehicle`` block of a log's metadata for ``config`` (JSON types)."""
    values = {k: getattr(config, k) for k in VEHICLE_KEYS}
    return {"nhc_lever_b_m": list(config.nhc_lever_b)} | {
        k: list(v) if isinstance(v, tuple) else v for k, v in values.items()
    }


def aid_config_from_vehicle(vehicle: dict[str, Any], source: str = "vehicle") -> AidConfig:
    """Return the :class:`AidConfig` of a log's ``vehicle`` block (``{}``: the defaults).

    An unknown key or a bad value is a ``ValueError`` that names ``source`` and the key.
    """

    def value(v: Any) -> Any:  # numbers as floats, lists as tuples: AidConfig's types
        def num(x: Any) -> Any:
            return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else x

        return tuple(num(x) for x in v) if isinstance(v, list) else num(v)

    for k in vehicle:
        if k not in VEHICLE_KEYS and k != "nhc_lever_b_m":
            known = ", ".join(("nhc_lever_b_m", *VEHICLE_KEYS))
            raise ValueError(f"{source}.{k}: unknown; expected one of {known}")
    try:
        return AidConfig(
            nhc_lever_b=value(vehicle.get("nhc_lever_b_m", [0.0, 0.0, 0.0])),
            **{k: value(v) for k, v in vehicle.items() if k in VEHICLE_KEYS},
        )
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: {exc}") from None


@dataclass(frozen=True)
class OdometerData:
    """Forward speeds ``speed`` (m,) m/s stamped ``t`` (m,); ``sigma`` m/s (scalar or (m,))."""

    t: ArrayLike
    speed: ArrayLike
    sigma: ArrayLike = 0.05
    lever_b: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: IMU to the rear-axle centre, m
    #: 1-sigma relative scale error of the speeds (wheel radius), not in ``sigma``: a
    #: constant the filter does not estimate, added as consider noise on the position.
    scale_sigma: float = 0.0
    #: 1-sigma rounding of the (wheel-averaged) distance at one reading, m (an encoder's
    #: ``2 pi r / (N sqrt(12 k))`` for N ticks a revolution and k wheels): each speed's
    #: rounding is the difference of two such, its part of ``sigma`` (``sqrt(2) tick_sigma_m
    #: / T`` over the interval T). 0: ``sigma`` is taken as white (ins.consider.ODO_TICK).
    tick_sigma_m: float = 0.0


@dataclass(frozen=True)
class GnssData:
    """Fixes ``lla`` (m, 3) (rad, rad, m) stamped ``t`` (m,); ``sigma`` NED m ((3,) or (m, 3))."""

    t: ArrayLike
    lla: ArrayLike
    sigma: ArrayLike = (2.0, 2.0, 4.0)
    lever_b: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: IMU to the antenna, m
    #: the part of ``sigma`` that is one slow error common to neighbouring fixes (multipath,
    #: atmosphere): a first-order Gauss-Markov error per axis of this 1-sigma, N, E, D m,
    #: and correlation time ``corr_time_s`` s, which the filter estimates
    #: (ins.consider.GNSS_ERR). 0: the fixes' errors are independent.
    corr_sigma_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    corr_time_s: float = 0.0

    @property
    def has_slow_error(self) -> bool:
        """Whether the fixes name a slow error for the filter to estimate."""
        return float(self.corr_time_s) > 0.0 and any(float(c) != 0.0 for c in self.corr_sigma_m)


@dataclass(frozen=True)
class MarkData:
    """Passes of the surveyed mark at ``lla`` (3,) at times ``t`` (k,); ``sigma`` (3,) m."""

    t: ArrayLike
    lla: ArrayLike
    sigma: ArrayLike = (0.05, 0.05, 0.05)
    lever_b: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: IMU to the point that passes it


def sample_index(
    t_samples: ArrayLike, t_meas: ArrayLike, tol: float
) -> tuple[NDArray[np.bool_], NDArray[np.intp]]:
    """``(kept, index)``: which measurements lie within ``tol`` of a sample, and its index."""
    ts = np.asarray(t_samples, float)
    tm = np.asarray(t_meas, float).reshape(-1)
    if ts.size == 0 or tm.size == 0:
        return np.zeros(tm.size, bool), np.zeros(0, np.int64)
    j = (
        np.clip(np.searchsorted(ts, tm), 1, ts.size - 1)
        if ts.size > 1
        else np.zeros(tm.size, np.int64)
    )
    if ts.size > 1:
        j = np.where(np.abs(ts[j - 1] - tm) <= np.abs(ts[j] - tm), j - 1, j)
    kept = np.abs(ts[j] - tm) <= tol
    return kept, j[kept]


def latest_within(
    t: ArrayLike, t_events: ArrayLike, hold: float, tol: float
) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
    """``(index, fresh)`` (n,): each time's latest event at or before it, and whether it holds.

    ``t_events`` (m,) increasing, on the clock of ``t`` (n,); an event within ``tol`` after
    a time counts as at it. ``index`` is that event's (0 where there is none), ``fresh``
    whether there is one and it is less than ``hold`` old, or at the time itself (so a
    ``hold`` of 0 keeps an event at its own time only). ``m`` must be at least 1.
    """
    t = np.asarray(t, float)
    te = np.asarray(t_events, float).reshape(-1)
    i = np.searchsorted(te, t + tol, side="right") - 1
    ic = np.maximum(i, 0)
    age = t - te[ic]
    return ic, (i >= 0) & ((age < hold - tol) | (np.abs(age) <= tol))


def gyro_sample_sigma(model: ImuErrorModel, dt: float) -> Array:
    """Std (3,) rad/s of the white noise in one gyro sample: the model's, else ``N/sqrt(dt)``."""
    return np.asarray(model.sample_sigmas(dt)[0], float)


def _every(config: AidConfig, key: str, dt: float) -> int:
    """Return the samples between updates ``config.<key>`` seconds apart (at least 1)."""
    return max(1, int(round(float(getattr(config, key)) / dt)))


def _spaced_within_runs(still: ArrayLike, every: int) -> NDArray[np.bool_]:
    """Mask of the every-th, 2 every-th, ... sample of each True run of ``still`` (n,)."""
    flag = np.zeros(np.size(still), dtype=bool)
    for a, b in runs(still):
        flag[a + every - 1 : b : every] = True
    return flag


def zero_runs(speed: ArrayLike, run: int) -> NDArray[np.bool_]:
    """Mask (m,) of the zero readings of ``speed`` (m,) amid ``run`` zero readings in a row.

    A reading is marked when it and the ``run // 2`` readings on each side are all zero
    (:attr:`AidConfig.odo_zero_run`; ``run`` odd, 0 marks none); the sequence's ends count
    as zero readings beyond it, so a run that meets an end is marked too.
    """
    if isinstance(run, bool) or not isinstance(run, (int, np.integer)) or run < 0 or (
        run and run % 2 == 0
    ):
        raise ValueError(f"odo_zero_run = {run!r}: expected 0 or an odd whole number >= 1")
    z = np.asarray(speed, float).reshape(-1) == 0.0
    if run == 0 or z.size == 0:
        return np.zeros(z.size, bool)
    h = run // 2
    pad = np.pad(z, h, constant_values=True)
    return np.convolve(pad, np.ones(run, int), mode="valid") == run


def rest_accel_noise(
    accel: ArrayLike,
    dt: float,
    window_s: float,
    model: ImuErrorModel,
    missing: ArrayLike | None = None,
) -> Array:
    """Accelerometer white-noise density^2 (n, 3), (m/s^2)^2/Hz, from the samples themselves.

    The variance of each axis over a centred window of ``window_s`` (edges padded with the
    end samples), made a density by the model's own ratio of density^2 to one sample's
    variance, ``N^2 / (sigma_s^2 dt)``; at least 1 % of the error model's density^2 and
    never above it (:attr:`AidConfig.rest_noise_window_s`). That ratio is 1 for white
    samples (``dt`` times the variance). An anti-alias low-pass, and the interpolation that
    advances a channel by its delay (``ins.pipeline.interpolated_noise``), lower one
    sample's variance but not the density that the velocity integrates: the paper's chain,
    its z accelerometer advanced by 0.37 of a sample, has 2.2. Meant for standstills only,
    where the samples vary by their noise alone. ``missing`` (n,) bool: samples that are no
    measurement (``ins.io.bridge_gaps``), left out of the variance (a window of none: the
    model's).
    """
    from numpy.lib.stride_tricks import sliding_window_view

    a = np.asarray(accel, float).reshape(-1, 3)
    half = max(1, int(round(0.5 * window_s / dt)))
    q_model = np.asarray(model.accel_noise_density_m_s2_rthz, float) ** 2
    s_a = np.asarray(model.sample_sigmas(dt)[1], float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(s_a > 0.0, q_model / (s_a * s_a * dt), 1.0)  # density^2 per variance
    if missing is not None and np.any(missing):
        real = ~np.asarray(missing, bool).reshape(-1)
        pad = np.pad(np.where(real[:, None], a, 0.0), ((half, half), (0, 0)), mode="edge")
        r = np.pad(real.astype(float), (half, half), mode="edge")[:, None]
        k = 2 * half + 1
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            cnt = sliding_window_view(r, k, axis=0).sum(axis=2)
            s1 = sliding_window_view(pad, k, axis=0).sum(axis=2)
            s2 = sliding_window_view(pad * pad, k, axis=0).sum(axis=2)
            var = (s2 - s1 * s1 / cnt) / np.maximum(cnt, 1.0)
            q = np.where(cnt > 1, var * dt * ratio, q_model)
    else:
        pad = np.pad(a, ((half, half), (0, 0)), mode="edge")
        with np.errstate(over="ignore", invalid="ignore"):  # a corrupt sample: its windows' own
            var = sliding_window_view(pad, 2 * half + 1, axis=0).var(axis=2)
        q = var * dt * ratio
    return np.clip(q, 0.01 * q_model, q_model)


def zupt_sigmas(t: ArrayLike, still: ArrayLike, config: AidConfig) -> Array:
    """Per-sample ZUPT sigma (n,) m/s: ``zupt_sigma_m_s``, grown at a stop's start by the settling.

    ``sqrt(s0^2 + (s1 exp(-age / tau))^2)`` with ``s0`` = ``zupt_sigma_m_s``, ``s1`` =
    ``zupt_settle_sigma_m_s``, ``tau`` = ``zupt_settle_tau_s`` and ``age`` the time since
    the standstill run of ``still`` (n,) that holds the sample began; a run under way at the
    first sample is taken as settled. Off (``s1`` = 0): ``s0`` everywhere.
    """
    t = np.asarray(t, float)
    still = np.asarray(still, bool).reshape(t.shape)
    s0, s1 = float(config.zupt_sigma_m_s), float(config.zupt_settle_sigma_m_s)
    out = np.full(t.shape, s0)
    if s1 <= 0.0:
        return out
    tau = float(config.zupt_settle_tau_s)
    for a, b in runs(still):
        if a > 0:  # a run under way at the log's start is taken as settled
            settle = s1 * np.exp(-(t[a:b] - t[a]) / tau)
            out[a:b] = np.sqrt(s0 * s0 + settle * settle)
    return out


def wheels_standing(t: ArrayLike, t_odo: ArrayLike, zero: ArrayLike) -> NDArray[np.bool_]:
    """Mask (n,) of the samples ``t`` whose latest odometer reading is a standing wheel's.

    ``t_odo`` (m,) the readings' times (increasing, on the samples' clock), ``zero`` (m,)
    bool: the reading is a zero amid zero readings (:func:`zero_runs`). A sample holds its
    latest reading at or before it for one reading interval (the readings' median spacing;
    a lone reading, its own sample only), so an odometer outage marks nothing.
    """
    t = np.asarray(t, float)
    to = np.asarray(t_odo, float).reshape(-1)
    z = np.asarray(zero, bool).reshape(to.shape)
    if t.size == 0 or to.size == 0:
        return np.zeros(t.size, bool)
    hold = float(np.median(np.diff(to))) if to.size > 1 else 0.0
    tol = 1e-9 * max(1.0, float(np.max(np.abs(t))))
    i, fresh = latest_within(t, to, hold, tol)
    return fresh & z[i]


def build_schedule(
    aids: str | frozenset[str],
    t: ArrayLike,
    gyro: ArrayLike,
    accel: ArrayLike,
    model: ImuErrorModel,
    *,
    standstill: ArrayLike | None = None,
    odometer: OdometerData | None = None,
    gnss: GnssData | None = None,
    mark: MarkData | None = None,
    config: AidConfig = AidConfig(),
    g: float | None = None,
    filled: ArrayLike | None = None,
) -> tuple[Schedule, Array]:
    """Build the per-sample :class:`Schedule` of an aid set; also returns the standstill mask (n,).

    ``standstill`` (n,) bool overrides the detector; ``g`` (m/s^2) is the local gravity
    for its gravity test (default: standard gravity). ``filled`` (n,) bool marks samples
    put back for dropped ones (``ins.io.bridge_gaps``): the detector and the rest noise
    take their windows' real samples only, since interpolated ones have no noise, and a
    long bridged gap would pass for a car at rest. Raises when an aid needs data that is
    not given (odo, gnss, mark).
    """  # fmt: skip
    names = parse_aids(aids) if isinstance(aids, str) else frozenset(aids)
    t = np.asarray(t, float)
    n = t.size
    dt = float(np.median(np.diff(t))) if n > 1 else 1.0
    still = np.zeros(n, bool)
    ga, aa = model.rest_offset_sigmas(dt)
    rest_var = np.r_[aa, ga] ** 2
    # The standstills are also where an undithered A/D's rest offset changes.
    if names & {"paper", "zupt"} or (names and rest_var.any()):
        if standstill is None:
            det = StandstillDetector.from_error_model(
                model, dt, window_s=config.detector_window_s, margin=config.detector_margin
            )
            still = det.detect(gyro, accel, dt, g, missing=filled)
        else:
            still = np.asarray(standstill, bool).reshape(n)
    s = Schedule(n)
    s.gyro_sigma = gyro_sample_sigma(model, dt)
    if rest_var.any() and n:
        # An undithered A/D's rest offset is new at every standstill and gone on the move
        # (ins.errorstate, "Rest offset"): where the car starts or stops, and at the first
        # sample if navigation starts on the move.
        s.rest_change[1:] = still[1:] != still[:-1]
        s.rest_change[0] = not still[0]
        s.rest_var = rest_var
    if names & {"paper", "zupt"}:
        s.vel_flag[:] = _spaced_within_runs(still, _every(config, "zupt_interval_s", dt))
        s.vel_sigma[:] = zupt_sigmas(t, still, config)[:, None]
        window_s = float(config.rest_noise_window_s)
        if window_s > 0.0:
            q = rest_accel_noise(accel, dt, window_s, model, missing=filled)
            s.still_q_a[still] = q[still]
        # zupt: observability-constrained standstill updates (ins.measurements.zupt_model);
        # paper: the paper's H = [0 I 0].
        s.zupt_oc[:] = 1.0 if "zupt" in names else 0.0
    if "zupt" in names:
        s.zaru_flag[:] = _spaced_within_runs(still, _every(config, "zaru_interval_s", dt))
        s.zaru_sigma = np.hypot(s.gyro_sigma, config.zaru_extra_rad_s)
    # What a standstill holds is the ZUPT's to measure, where the aid set has one (paper,
    # zupt); without one the NHC and the odometer's zero readings say it there too.
    zupt = bool(names & {"paper", "zupt"})
    if "nhc" in names:
        every = _every(config, "nhc_interval_s", dt)
        s.nhc_flag[:] = (np.logical_not(still) if zupt else True) & (np.arange(n) % every == 0)
        s.nhc_sigma = np.asarray(config.nhc_sigma_m_s, float)
        s.nhc_sigma_speed = np.asarray(config.nhc_sigma_per_speed, float)
        s.nhc_sigma_rate = np.asarray(config.nhc_sigma_per_rate, float)
        s.nhc_lever = np.asarray(config.nhc_lever_b, float)
        s.nhc_slip = np.array([float(config.nhc_slip_s)])
    s.second_order = second_order_weights(config.second_order)
    tol = 0.5 * dt
    for name, data, key in (("odo", odometer, "odometer"), ("gnss", gnss, "gnss"),
                            ("mark", mark, "mark")):  # fmt: skip
        if name in names and data is None:
            raise ValueError(
                f"aids: '{name}' needs {key} measurements, none were given (navigate's "
                f"aux['{key}'], as ins.aids.read_{key}_csv reads them)"
            )
    if "odo" in names and odometer is not None:
        kept, j = sample_index(t, np.asarray(odometer.t, float) + config.imu_delay_s, tol)
        speed = np.asarray(odometer.speed, float).reshape(-1)
        creep = zero_runs(speed, config.odo_zero_run)
        s.odo_z[j] = speed[kept]
        # A zero reading at a standstill is left to the ZUPT, which measures the whole
        # velocity: a wheel that does not turn has no tick-quantisation error, so its
        # sigma would be far too large (NIS 0.05 of 1 at the stops). So is one amid zero
        # readings off a standstill (AidConfig.odo_zero_run). Without a ZUPT they are
        # the only word on the standing car's speed, and stay.
        if zupt:
            s.odo_flag[j] = ~creep[kept]
            s.odo_flag = s.odo_flag & ~(still & (s.odo_z == 0.0))
        else:
            s.odo_flag[j] = True
        if "nhc" in names and config.nhc_stopped_sigma_m_s > 0.0:
            standing = wheels_standing(t, t[j], creep[kept])
            s.nhc_lat_sigma[standing & ~still] = float(config.nhc_stopped_sigma_m_s)
        s.odo_sigma[j] = np.broadcast_to(np.asarray(odometer.sigma, float), kept.shape)[kept]
        s.odo_lever = np.asarray(odometer.lever_b, float)
        s.odo_mean = np.array([float(config.odo_interval_mean)])
        s.odo_slip = np.array([float(config.odo_slip_s)])
        if config.odo_noise not in ODO_NOISE:
            raise ValueError(
                f"odo_noise = {config.odo_noise!r}: expected one of {', '.join(ODO_NOISE)}"
            )
        ticks = config.odo_noise == "ticks"
        roll = np.asarray(config.odo_roll_sigma, float)
        tau = float(config.odo_roll_tau_s)
        if ticks and tau > 0.0 and roll.any():
            s.odo_roll = np.r_[roll, tau]
        s.odo_scale = np.array([float(odometer.scale_sigma)])
        tick = float(odometer.tick_sigma_m)
        if not tick >= 0.0:
            raise ValueError(f"odometer tick_sigma_m = {tick!r}: expected a number >= 0")
        if ticks and tick == 0.0:
            raise ValueError(
                "odo_noise = 'ticks': the odometer data has no tick_sigma_m (expected > 0)"
            )
        if ticks:
            # Each reading's interval, and whether the previous reading is applied too (at
            # its own sample): then this speed's rounding shares that reading's.
            tm = np.asarray(odometer.t, float).reshape(-1)
            gaps = np.diff(tm)
            gaps = np.r_[gaps[:1] if gaps.size else [dt], gaps]
            idx = np.flatnonzero(kept)
            applied = np.zeros(tm.size, bool)
            applied[idx] = s.odo_flag[j]
            at = np.full(tm.size, -1)
            at[idx] = j
            chain = np.zeros(tm.size, bool)
            chain[1:] = applied[:-1] & (at[:-1] != at[1:])
            s.odo_dt[j] = gaps[idx]
            s.odo_chain[j] = chain[idx]
            s.odo_tick = np.array([tick])
    if "gnss" in names and gnss is not None:
        kept, j = sample_index(t, np.asarray(gnss.t, float) + config.imu_delay_s, tol)
        s.gnss_flag[j] = True
        s.gnss_lla[j] = np.asarray(gnss.lla, float).reshape(-1, 3)[kept]
        s.gnss_sigma[j] = np.broadcast_to(np.asarray(gnss.sigma, float), (kept.size, 3))[kept]
        s.gnss_lever = np.asarray(gnss.lever_b, float)
        if gnss.has_slow_error:
            corr = np.asarray(gnss.corr_sigma_m, float).reshape(3)
            sig = np.broadcast_to(np.asarray(gnss.sigma, float), (np.size(gnss.t), 3))
            low = np.flatnonzero((sig < corr * (1.0 - 1e-9)).any(axis=1))
            if low.size:
                raise ValueError(
                    f"gnss: the fix at t = {float(np.asarray(gnss.t)[low[0]]):.3f} s has sigma "
                    f"{sig[low[0]].tolist()} m, below its slow error corr_sigma_ned_m = "
                    f"{corr.tolist()}: expected the slow error to be a part of each fix's sigma"
                )
            s.gnss_corr = np.r_[corr, float(gnss.corr_time_s)]
    if "mark" in names and mark is not None:
        _, j = sample_index(t, mark.t, tol)
        s.mark_flag[j] = True
        s.mark_lla = np.asarray(mark.lla, float).reshape(3)
        s.mark_sigma = np.broadcast_to(np.asarray(mark.sigma, float), (3,)).copy()
        s.mark_lever = np.asarray(mark.lever_b, float)
    if config.gate_p > 0:
        s.gate = np.r_[np.inf, chi2.isf(config.gate_p, [1, 2, 3])]
    _aid_param_priors(s, config)
    return s, still


def _aid_param_priors(s: Schedule, config: AidConfig) -> None:
    """Set the schedule's priors of the estimated aid-model parameters (others stay 0)."""
    est = set(parse_aid_params(config.estimate_aid_params))
    for key, sig, (a, b) in (
        ("nhc_param_sigma", config.nhc_param_sigma, (AID_PARAMS["nhc_x"], AID_PARAMS["nhc_slip"])),
        ("odo_param_sigma", config.odo_param_sigma, (AID_PARAMS["odo_y"], AID_PARAMS["odo_turn"])),
    ):  # fmt: skip
        v = np.asarray(sig, float)
        for i, c in enumerate((a, b)):
            if c in est and not v[i] > 0.0:
                raise ValueError(
                    f"{key} = {sig!r}: estimate_aid_params needs a prior > 0 for every "
                    "parameter it names"
                )
        setattr(s, key, np.where([a in est, b in est], v, 0.0))


#: A 15-state vector at the CSV edge (nav_sigma.csv, innovations.csv): the attitude in deg,
#: the gyro bias in deg/h, the rest in SI units; :func:`csv_label` renames its columns.
CSV_STATE_SCALE = np.r_[np.ones(6), np.full(3, np.degrees(1.0)), np.ones(3),
                        np.full(3, np.degrees(1.0) * 3600.0)]  # fmt: skip


def csv_label(label: str) -> str:
    """Return a state column label (SI, rad) as the CSV edge names it (deg, deg/h)."""
    return label.replace("_rad_s", "_deg_h").replace("_rad", "_deg")


#: innovations.csv's columns of :attr:`InnovationLog.change`
CHANGE_CSV_LABELS = tuple(csv_label(lab) for lab in es.CHANGE_LABELS)


@dataclass(frozen=True)
class InnovationLog:
    """One row per update: ``t`` (u,) s, ``type`` (u,), ``y``/``sigma`` (u, 3), ``nis`` (u,).

    ``change`` (u, 15): what each update did to the estimate (``ins.errorstate``'s
    ``CHANGE_LABELS``: the NED position and velocity moves, the nav-frame rotation of the
    attitude, whose down component is the heading's change, and the bias estimates'
    changes; zero for a rejected update). Summed by type (:meth:`summary`) it says which
    aid moved the solution, and how far.
    """

    t: Array
    type: NDArray[np.int64]
    y: Array
    sigma: Array
    nis: Array
    change: Array

    def of(self, name: str) -> InnovationLog:
        """Select the rows of one measurement type (``"velocity"``, ``"zaru"``, ...)."""
        k = self.type == TYPE_NAMES.index(name)
        return InnovationLog(
            self.t[k], self.type[k], self.y[k], self.sigma[k], self.nis[k], self.change[k]
        )

    def summary(self) -> dict[str, dict[str, Any]]:
        """Per measurement type present: what its updates saw and what they did.

        ``count`` updates (``rejected`` of them by the gate), innovation ``dim``, the mean
        ``mean_nis`` and the whiteness test ``lag1_correlation`` with its 95 % limit
        ``lag1_bound`` (:meth:`lag1_sums`; None below two updates a run apart); the summed
        change of the heading ``heading_change_deg`` (net) and ``heading_change_abs_deg``
        (of the magnitudes), and ``position_change_m``, the summed horizontal moves of the
        position. A type of more than one component also has ``components``: per component
        (:data:`ins.measurements.TYPE_COMPONENTS`) ``mean_z2``, the mean of ``(y /
        sigma)^2`` (:meth:`component_sums`, 1 expected), and its own whiteness test.
        """
        out: dict[str, dict[str, Any]] = {}
        for code, name in enumerate(TYPE_NAMES):
            k = self.type == code
            if not k.any():
                continue
            yaw = np.degrees(self.change[k, es.PSI + 2])
            white = lag1_correlation(self.lag1_sums(name))
            out[name] = {
                "count": int(k.sum()),
                "rejected": int(np.sum(self.nis[k] < 0)),
                "dim": int(np.sum(np.isfinite(self.y[np.flatnonzero(k)[0]]))),
                "mean_nis": float(np.mean(np.abs(self.nis[k]))),
                "lag1_correlation": white["correlation"],
                "lag1_bound": white["bound"],
                "heading_change_deg": float(yaw.sum()),
                "heading_change_abs_deg": float(np.abs(yaw).sum()),
                "position_change_m": float(np.hypot(*self.change[k, 0:2].T).sum()),
            }
            if out[name]["dim"] > 1:  # each component's size and whiteness
                parts: dict[str, Any] = {}
                for i, (z2, m) in enumerate(self.component_sums(name)):
                    w = lag1_correlation(self.lag1_sums(name, i))
                    parts[TYPE_COMPONENTS[code][i]] = {
                        "mean_z2": z2 / m if m else None,
                        "lag1_correlation": w["correlation"],
                        "lag1_bound": w["bound"],
                    }
                out[name]["components"] = parts
        return out

    def lag1_sums(
        self, name: str, component: int | None = None
    ) -> tuple[float, float, float, int]:
        """Return the whiteness test's sums ``(sum zz', sum z^2, sum z'^2, n)`` of one type.

        ``z = y / sigma`` per component (its predicted sigma), ``z'`` the same component of
        the type's next accepted update, over the pairs of accepted updates one update
        interval apart (the median spacing of the type's updates; gaps between its runs,
        and the pairs a rejected update would have split, are left out), ``n``
        the number of component pairs. A consistent filter's innovations are white, so
        ``sum zz' / sqrt(sum z^2 sum z'^2)`` (:func:`lag1_correlation`) is about
        ``N(0, 1 / n)``: the NIS tests their size, this their independence. Summed over
        runs the sums pool. ``component`` (an index into the type's
        :data:`ins.measurements.TYPE_COMPONENTS`) keeps that one component: pooled, the
        components can hide each other (on triangle-3-stops the NHC's lateral innovations
        are correlated and its vertical ones are not); the pooled sums are the sums of the
        components'.
        """
        sel = self.of(name)
        if sel.t.size < 2:
            return 0.0, 0.0, 0.0, 0
        step = float(np.median(np.diff(sel.t)))  # of all its updates, the rejected too
        t, z = sel._accepted_normalised()
        if component is not None:
            z = z[:, [component]]
        pair = np.abs(np.diff(t) - step) < 0.25 * step
        a, b = z[:-1][pair], z[1:][pair]
        fin = np.isfinite(a) & np.isfinite(b)
        a, b = a[fin], b[fin]
        return float(np.sum(a * b)), float(np.sum(a * a)), float(np.sum(b * b)), int(a.size)

    def _accepted_normalised(self) -> tuple[Array, Array]:
        """Stamps (a,) and ``y / sigma`` (a, 3) of the accepted updates (NIS >= 0)."""
        ok = self.nis >= 0
        return self.t[ok], self.y[ok] / self.sigma[ok]

    def component_sums(self, name: str) -> list[tuple[float, int]]:
        """Per component of one type: ``(sum z^2, n)`` over its accepted updates.

        ``z = y / sigma`` with ``sigma`` the component's predicted sigma (``sqrt(S_ii)``),
        so ``sum z^2 / n`` is 1 for a consistent filter, component by component: where the
        NIS is too small or too large, this says which component makes it so. Summed over
        runs the sums pool. Components as :data:`ins.measurements.TYPE_COMPONENTS`.
        """
        _, z = self.of(name)._accepted_normalised()
        dim = len(TYPE_COMPONENTS[TYPE_NAMES.index(name)])
        out = []
        for i in range(dim):
            zi = z[:, i][np.isfinite(z[:, i])]
            out.append((float(np.sum(zi * zi)), int(zi.size)))
        return out

    def write_csv(self, path) -> None:
        """innovations.csv: t_s, type, unit, dim, y1..y3, sigma1..sigma3, nis, accepted, d_*.

        ``d_*``: the change of the estimate, :data:`CHANGE_CSV_LABELS`.
        """

        def write(fh):
            w = csv.writer(fh)
            w.writerow(
                [
                    "t_s",
                    "type",
                    "unit",
                    "dim",
                    "y1",
                    "y2",
                    "y3",
                    "sigma1",
                    "sigma2",
                    "sigma3",
                    "nis",
                    "accepted",
                    *CHANGE_CSV_LABELS,
                ]
            )
            change = self.change * CSV_STATE_SCALE
            for i in range(self.t.size):
                dim = int(np.sum(np.isfinite(self.y[i])))
                w.writerow(
                    [
                        f"{self.t[i]:.4f}",
                        TYPE_NAMES[self.type[i]],
                        TYPE_UNITS[self.type[i]],
                        dim,
                        *(f"{v:.6g}" for v in self.y[i]),
                        *(f"{v:.6g}" for v in self.sigma[i]),
                        f"{abs(self.nis[i]):.6g}",
                        int(self.nis[i] >= 0),
                        *(f"{v:.6g}" for v in change[i]),
                    ]
                )

        atomic_write(path, write)


@dataclass(frozen=True)
class NavResult:
    """Filter output on a log.

    Rows at ``solution.t`` (the initial state first for ``interval_mean``): bias estimates
    (m, 6), 1-sigma (m, 15); the innovation log; the standstill mask of the samples (n,).
    Where ``velocity_second_order``, the velocity block of ``sigma`` and ``P`` holds the
    second order of the velocity error in the attitude error as well
    (``ins.errorstate.ErrorStateFilter``, "Reported covariance").
    """

    solution: NavSolution
    bias: Array
    sigma: Array
    innovations: InnovationLog
    standstill: Array
    aids: frozenset[str] = field(default_factory=frozenset)
    P: Array | None = None  #: (m, 15, 15) covariance per row, when recorded
    #: consider parameters at the end (ins.consider.N_CONSIDER): estimates, 1-sigma
    c_hat: Array | None = None
    c_sigma: Array | None = None
    velocity_second_order: bool = False

    def predicted_twodrms_m(self, t_from: float | None = None, t_to: float | None = None) -> float:
        """``2 sqrt(mean(P_NN + P_EE))`` over rows in [t_from, t_to] (default: the last row)."""
        t = self.solution.t
        if t_from is None and t_to is None:
            k = np.array([t.size - 1])
        else:
            lo = -np.inf if t_from is None else t_from
            hi = np.inf if t_to is None else t_to
            k = np.flatnonzero((t >= lo) & (t <= hi))
            if k.size == 0:
                raise ValueError(f"predicted_twodrms_m: no rows in [{t_from}, {t_to}]")
        return float(2.0 * np.sqrt(np.mean(self.sigma[k, 0] ** 2 + self.sigma[k, 1] ** 2)))

    def write_nav_sigma_csv(self, path) -> None:
        """Write nav_sigma.csv: ``t_s``, 1-sigma of every state (angles deg, gyro bias deg/h)."""
        labels = ["sigma_" + csv_label(lab) for lab in es.STATE_LABELS]
        data = self.sigma * CSV_STATE_SCALE

        def write(fh):
            w = csv.writer(fh)
            w.writerow(["t_s", *labels])
            for i in range(data.shape[0]):
                w.writerow([f"{self.solution.t[i]:.4f}", *(f"{v:.6g}" for v in data[i])])

        atomic_write(path, write)


def run_nav(
    t: ArrayLike,
    gyro: ArrayLike,
    accel: ArrayLike,
    *,
    kind: str,
    t0: float | None,
    x0: ArrayLike,
    sigmas: es.InitialSigmas,
    model: ImuErrorModel,
    aids: str = "none",
    bias0: ArrayLike = (0.0,) * 6,
    vertical: str = "damped",
    h_ref: float | None = None,
    standstill: ArrayLike | None = None,
    odometer: OdometerData | None = None,
    gnss: GnssData | None = None,
    mark: MarkData | None = None,
    config: AidConfig = AidConfig(),
    record_cov: bool = False,
    P0: ArrayLike | None = None,
    filled: ArrayLike | None = None,
) -> NavResult:
    """Run the closed-loop 15-state filter with an aid set on a whole IMU log.

    ``t`` (n,) stamps s, raw ``gyro`` (n, 3) rad/s and ``accel`` (n, 3) m/s^2 of sample
    ``kind``; ``x0`` (10,) the initial state (:func:`ins.strapdown.initial_state`) at
    ``t0`` (``interval_mean``: the stamp before the first sample, default
    ``t[0] - (t[1] - t[0])``; ``point``: ``t[0]``); ``bias0`` (6,) initial bias estimates
    [b_a, b_g] (e.g. the calibration), ``sigmas`` their and the state's 1-sigma.
    ``record_cov`` keeps the full covariance of every row (``NavResult.P``); ``P0``
    (15, 15) overrides ``sigmas.covariance(yaw)`` (e.g. ``levelled=True``); ``filled``
    (n,) marks samples put back for dropped ones (:func:`build_schedule`).
    """  # fmt: skip
    if kind not in KINDS:
        raise ValueError(f"kind = {kind!r}: expected one of {', '.join(KINDS)}")
    t = np.asarray(t, float)
    x0 = np.asarray(x0, float)
    if kind == "interval_mean" and t0 is None:
        if t.size < 2:
            raise ValueError("t0: required for a single interval_mean sample")
        t0 = float(t[0] - (t[1] - t[0]))
    if kind == "point":
        t0 = float(t[0]) if t0 is None else t0
    if t0 is None:
        raise ValueError(f"t0: required for kind = {kind!r}")
    names = parse_aids(aids)
    sched, still = build_schedule(
        names,
        t,
        gyro,
        accel,
        model,
        standstill=standstill,
        odometer=odometer,
        gnss=gnss,
        mark=mark,
        config=config,
        g=float(earth.gravity(x0[0], x0[2])),
        filled=filled,
    )
    P0 = (
        sigmas.covariance(float(euler_from_quat(x0[6:10])[2]))
        if P0 is None
        else np.asarray(P0, float)
    )
    flt = es.ErrorStateFilter(
        x0,
        P0,
        es.FilterNoise.from_error_model(model),
        t0=t0,
        bias0=bias0,
        kind=kind,
        vertical=vertical,
        h_ref=h_ref,
        hold_sigma=config.hold_sigma,
        estimate=parse_scale_factors(config.estimate_scale_factors)
        + parse_aid_params(config.estimate_aid_params),
    )
    out = flt.run(t, gyro, accel, sched, record_cov=record_cov)
    ts, xs, bs, ss, Ps = out.t, out.x, out.bias, out.sigma, out.P
    if kind == "interval_mean":
        ts = np.r_[t0, ts]
        xs = np.vstack([x0, xs])
        bs = np.vstack([np.asarray(bias0, float), bs])
        ss = np.vstack([np.sqrt(np.diag(P0)), ss])
        Ps = None if Ps is None else np.concatenate([P0[None], Ps])
    log = InnovationLog(
        out.upd_t, out.upd_type, out.upd_y, out.upd_sigma, out.upd_nis, out.upd_change
    )
    return NavResult(
        NavSolution.from_states(ts, xs), bs, ss, log, still, names, Ps, out.c_hat, out.c_sigma,
        out.velocity_second_order,
    )


def nis_band_fraction(nis: ArrayLike, dof: int, runs: int = 1, p: float = 0.95) -> float:
    """Fraction of (run-averaged) NIS values inside the two-sided ``p`` chi-square band.

    ``nis`` (..., runs) or (u,) for one run; with ``runs`` > 1 the last axis is averaged
    and compared with ``chi2(dof * runs) / runs``.
    """
    a = np.abs(np.asarray(nis, float))
    if runs > 1:
        a = a.mean(axis=-1)
    lo, hi = chi2.ppf([(1 - p) / 2, (1 + p) / 2], dof * runs) / runs
    return float(np.mean((a >= lo) & (a <= hi)))


def lag1_correlation(sums: ArrayLike, p: float = 0.95) -> dict[str, float | int | None]:
    """Return the whiteness test of :meth:`InnovationLog.lag1_sums` (one tuple, or rows pooled).

    ``correlation`` ``sum zz' / sqrt(sum z^2 sum z'^2)``; ``bound`` its two-sided ``p``
    limit for white innovations, ``1.96 / sqrt(n)`` at 95 % (n component pairs); ``pairs``
    n. ``correlation`` and ``bound`` are None without pairs.
    """
    a = np.atleast_2d(np.asarray(sums, float)).sum(axis=0)
    n = int(a[3])
    if n == 0 or not a[1] > 0 or not a[2] > 0:
        return {"correlation": None, "bound": None, "pairs": n}
    return {
        "correlation": float(a[0] / np.sqrt(a[1] * a[2])),
        "bound": float(norm.ppf((1 + p) / 2) / np.sqrt(n)),
        "pairs": n,
    }


# --- pipeline adapter and aiding-log files ----------------------------------------------------


def initial_sigmas(
    model: ImuErrorModel,
    rpy_sigma: ArrayLike,
    *,
    calibrated_s: float = 0.0,
    dt: float = 0.05,
    pos_m: float = 0.01,
    vel_m_s: float = 0.01,
) -> es.InitialSigmas:
    """Return the initial sigmas after a static start (surveyed position, at rest, aligned).

    Uncalibrated biases get the model's turn-on and drift. A static calibration over
    ``calibrated_s`` seconds measures the mean of the gyro bias and of the vertical
    accelerometer bias over the window, and navigation starts at its end. What is left is
    the window's white noise, ``N / sqrt(T)``, and the Gauss-Markov drift between the
    window's mean and its end (:func:`drift_since_window_mean`; at least 1 % of the drift);
    the horizontal accelerometer bias stays (absorbed by the levelling, see
    :meth:`ins.errorstate.InitialSigmas.covariance` with ``levelled=True``).

    For the paper's gyros (0.3 deg/s of drift, 300 s) the drift term is 0.95 mrad/s over a
    15 s window, the white noise 0.17 mrad/s. Measured with an IMU whose errors are exactly
    the filter's model (30 seeds): the gyro residual at the end of the window is 0.9-1.4
    mrad/s rms per axis over its last second, 0.66 mrad/s of which is that second's noise.
    """  # fmt: skip
    sig = es.InitialSigmas.from_model(model, rpy_sigma, pos_m=pos_m, vel_m_s=vel_m_s)
    if calibrated_s <= 0:
        return sig
    T = float(calibrated_s)

    def left(density: ArrayLike, drift: ArrayLike, corr: ArrayLike) -> Array:
        white = np.asarray(density, float) ** 2 / T
        walk = drift_since_window_mean(np.asarray(drift, float), np.asarray(corr, float), T)
        return np.maximum(np.sqrt(white + walk), 0.01 * np.asarray(drift, float))

    m = model
    bg = left(m.gyro_noise_density_rad_s_rthz, m.gyro_bias_drift_rad_s, m.gyro_bias_corr_time_s)
    ba_cal = left(
        m.accel_noise_density_m_s2_rthz, m.accel_bias_drift_m_s2, m.accel_bias_corr_time_s
    )
    ba = np.asarray(sig.accel_bias_m_s2, float).copy()
    ba[2] = ba_cal[2]
    return es.InitialSigmas(pos_m, vel_m_s, rpy_sigma, ba, bg)


def drift_since_window_mean(sigma: ArrayLike, tau: ArrayLike, T: float) -> Array:
    """Variance of ``b(T) - mean(b over [0, T])`` for a stationary first-order Gauss-Markov ``b``.

    ``sigma`` its steady-state std and ``tau`` its correlation time (per axis). With
    ``x = T / tau``: ``sigma^2 (1 + 2/x - 2 (1 - e^-x)/x - 2 (1 - e^-x)/x^2)``, which is
    ``sigma^2 (2x/3 - x^2/4 + ...)`` for a short window: the random walk's ``q T / 3``
    with ``q = 2 sigma^2 / tau``.
    """
    s2 = np.asarray(sigma, float) ** 2
    x = float(T) / np.asarray(tau, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        e = -np.expm1(-x)
        exact = 1.0 + 2.0 / x - 2.0 * e / x - 2.0 * e / x**2
    series = 2.0 * x / 3.0 - x**2 / 4.0 + x**3 / 15.0
    return s2 * np.where(x < 1e-3, series, exact)


def run(
    t,
    gyro,
    accel,
    *,
    kind,
    rate_hz,
    t0,
    init,
    q0,
    alignment,
    error_model,
    options,
    aux,
    calibrated=False,
    filled=None,
):  # noqa: ANN001, ANN201 - the signature ins.pipeline calls
    """Run the aided filter as :func:`ins.pipeline.navigate` calls it; ``(solution, extras)``.

    ``extras``: ``"writer"`` (callable ``out_dir -> {name: path}`` writing nav_sigma.csv and
    innovations.csv), ``"predicted_twodrms_m"`` (at the end of the run), ``"result"`` (the
    :class:`NavResult`), ``"updates"`` (per measurement type, :meth:`InnovationLog.summary`:
    counts, mean NIS, and how far its updates moved the heading and the position) and, when
    the filter estimates scale factors, ``"estimated_scale_factors"`` (name -> estimate and
    1-sigma at the end of the run, ppm), and with a GNSS log that names its slow error,
    ``"estimated_gnss_error"`` (its estimate and 1-sigma at the end of the run, N, E, D m).
    """  # fmt: skip
    if alignment is not None and not alignment.usable:
        # A linearised filter does not survive an attitude this far off (measured: the paper
        # IMU's gyrocompass yaw sigma is 11215 deg, and the run goes to NaN within seconds).
        remedy = (  # a known heading's yaw is given: the window or a unit is off
            "expected a log that starts at rest, in the units its reader was told"
            if alignment.method == "known_heading"
            else "give a known initial yaw (insbench nav --init-yaw-deg, scenario nav.yaw = "
            '"heading") or use aids = none'
        )
        raise ValueError(
            f"aids = {options.aids!r}: the {alignment.method} alignment is unusable "
            f"({alignment.reason}); {remedy}"
        )
    if alignment is not None:
        rpy_sigma = alignment.sigma_rpy
    else:  # attitude given (the bench's truth alignment)
        rpy_sigma = np.radians([0.01, 0.01, 0.01])
    sig = initial_sigmas(
        error_model,
        rpy_sigma,
        calibrated_s=options.calibrate_s if calibrated else 0.0,
        pos_m=float(getattr(init, "sigma_pos_m", 0.01)),
    )
    config = aux.get("aid_config", AidConfig())
    x0 = np.r_[init.lat, init.lon, init.alt, np.asarray(init.v_n, float), np.asarray(q0, float)]
    roll, pitch, yaw = (float(a) for a in euler_from_quat(q0))
    names = parse_aids(options.aids)
    res = run_nav(
        t, gyro, accel, kind=kind, t0=t0 if kind == "interval_mean" else None, x0=x0,
        sigmas=sig, model=error_model, aids=options.aids, vertical=options.vertical,
        h_ref=init.alt, odometer=aux.get("odometer"), gnss=aux.get("gnss"),
        mark=aux.get("mark"), config=config,
        P0=sig.covariance(yaw, levelled=alignment is not None, roll_pitch=(roll, pitch)),
        record_cov=bool(aux.get("record_cov", False)), filled=filled,
    )  # fmt: skip

    def writer(out) -> dict[str, str]:
        from pathlib import Path

        out = Path(out)
        res.write_nav_sigma_csv(out / "nav_sigma.csv")
        res.innovations.write_csv(out / "innovations.csv")
        return {
            "nav_sigma": str(out / "nav_sigma.csv"),
            "innovations": str(out / "innovations.csv"),
        }

    extras = {"writer": writer, "predicted_twodrms_m": res.predicted_twodrms_m(), "result": res,
              "updates": res.innovations.summary(), "aids": sorted(names)}  # fmt: skip
    estimated = parse_scale_factors(config.estimate_scale_factors)
    if estimated and res.c_hat is not None and res.c_sigma is not None:
        by_index = {v: k for k, v in SCALE_FACTORS.items()}
        extras["estimated_scale_factors"] = {
            by_index[c]: {"estimate_ppm": float(res.c_hat[c] * 1e6),
                          "sigma_ppm": float(res.c_sigma[c] * 1e6)}
            for c in estimated
        }  # fmt: skip
    params = parse_aid_params(config.estimate_aid_params)
    if params and res.c_hat is not None and res.c_sigma is not None:
        by_index = {v: k for k, v in AID_PARAMS.items()}
        unit = {"nhc_x": "m", "nhc_slip": "s", "odo_y": "m", "odo_turn": "s"}
        extras["estimated_aid_params"] = {
            by_index[c]: {f"estimate_{unit[by_index[c]]}": float(res.c_hat[c]),
                          f"sigma_{unit[by_index[c]]}": float(res.c_sigma[c])}
            for c in params
        }  # fmt: skip
    gnss = aux.get("gnss")
    modelled = "gnss" in names and gnss is not None and gnss.has_slow_error
    if modelled and res.c_hat is not None and res.c_sigma is not None:
        g = slice(GNSS_ERR, GNSS_ERR + 3)
        extras["estimated_gnss_error"] = {"estimate_ned_m": res.c_hat[g].tolist(),
                                          "sigma_ned_m": res.c_sigma[g].tolist()}  # fmt: skip
    return res.solution, extras


def write_odometer_csv(path, data: OdometerData) -> None:
    """odometer.csv: ``t_s, speed_m_s, sigma_m_s``; lever arm, scale and tick sigma in a comment."""
    _write_rows(
        path,
        f"# lever_b_m = {list(map(float, data.lever_b))}; "
        f"scale_sigma = {float(data.scale_sigma)!r}; "
        f"tick_sigma_m = {float(data.tick_sigma_m)!r}",
        ["t_s", "speed_m_s", "sigma_m_s"],
        np.column_stack([data.t, data.speed, np.broadcast_to(data.sigma, np.shape(data.t))]),
    )


#: What ``ins.pipeline.navigate``'s ``aux`` takes, by key: the type of each value.
AUX_TYPES: dict[str, type] = {
    "aid_config": AidConfig, "odometer": OdometerData, "gnss": GnssData, "mark": MarkData,
    "record_cov": bool,
}  # fmt: skip


def check_aux(aux: dict[str, Any]) -> None:
    """Refuse an ``aux`` key that nothing reads (a misspelt one was ignored) or a wrong type."""
    for key, value in aux.items():
        if key not in AUX_TYPES:
            raise ValueError(f"aux[{key!r}]: expected a key of {', '.join(AUX_TYPES)}")
        want = AUX_TYPES[key]
        if want is bool:
            if not isinstance(value, bool | np.bool_):
                raise ValueError(f"aux[{key!r}] = {value!r}: expected True or False")
        elif not isinstance(value, want):
            raise ValueError(
                f"aux[{key!r}] is of type {type(value).__name__}: expected ins.aids.{want.__name__}"
            )


def read_odometer_csv(path) -> OdometerData:
    """Read :func:`write_odometer_csv` output."""
    first, lever, a = _read_rows(
        path, ("t_s", "speed_m_s", "sigma_m_s"), positive=("sigma_m_s",)
    )
    return OdometerData(
        a[:, 0], a[:, 1], a[:, 2], lever, scale_sigma=_header_number(first, "scale_sigma", path),
        tick_sigma_m=_header_number(first, "tick_sigma_m", path),
    )


def write_gnss_csv(path, data: GnssData) -> None:
    """gnss.csv: ``t_s, lat_deg, lon_deg, alt_m, sigma_n_m, sigma_e_m, sigma_d_m``.

    The lever arm and the correlated error's sigma and time go in a comment.
    """
    lla = np.asarray(data.lla, float)
    sig = np.broadcast_to(np.asarray(data.sigma, float), lla.shape)
    a = np.column_stack([data.t, np.degrees(lla[:, 0]), np.degrees(lla[:, 1]), lla[:, 2], sig])
    _write_rows(
        path,
        f"# lever_b_m = {list(map(float, data.lever_b))}; "
        f"corr_sigma_ned_m = {list(map(float, data.corr_sigma_m))}; "
        f"corr_time_s = {float(data.corr_time_s)!r}",
        ["t_s", "lat_deg", "lon_deg", "alt_m", "sigma_n_m", "sigma_e_m", "sigma_d_m"],
        a,
        fmt=["%.4f", "%.10f", "%.10f", "%.4f", "%.4f", "%.4f", "%.4f"],
    )


def read_gnss_csv(path) -> GnssData:
    """Read :func:`write_gnss_csv` output (no correlated error named: independent fixes)."""
    first, lever, a = _read_rows(
        path, ("t_s", "lat_deg", "lon_deg", "alt_m", "sigma_n_m", "sigma_e_m", "sigma_d_m"),
        positive=("sigma_n_m", "sigma_e_m", "sigma_d_m"),
    )
    lla = np.column_stack([np.radians(a[:, 1]), np.radians(a[:, 2]), a[:, 3]])
    corr: tuple[float, float, float] = (0.0, 0.0, 0.0)
    if _header_value(first, "corr_sigma_ned_m") is not None:
        corr = _header_triple(first, "corr_sigma_ned_m", path)
    tau = _header_number(first, "corr_time_s", path)
    if min(corr) < 0 or tau < 0:
        raise ValueError(
            f"{path}: corr_sigma_ned_m = {list(corr)}, corr_time_s = {tau!r}: expected "
            "3 numbers >= 0 and a time >= 0 s"
        )
    return GnssData(a[:, 0], lla, a[:, 4:7], lever, corr_sigma_m=corr, corr_time_s=tau)


def write_mark_csv(path, data: MarkData) -> None:
    """mark.csv: ``t_s``, one row a pass; the mark (deg, deg, m), sigma and lever in a comment."""
    lla = np.asarray(data.lla, float).reshape(3)
    pos = [float(np.degrees(lla[0])), float(np.degrees(lla[1])), float(lla[2])]
    _write_rows(
        path,
        f"# lever_b_m = {list(map(float, data.lever_b))}; lla_deg_deg_m = {pos}; "
        f"sigma_ned_m = {list(map(float, np.broadcast_to(data.sigma, (3,))))}",
        ["t_s"],
        np.asarray(data.t, float).reshape(-1, 1),
    )


def read_mark_csv(path) -> MarkData:
    """Read :func:`write_mark_csv` output (no rows: a run that never passed the mark)."""
    first, lever, a = _read_rows(path, ("t_s",), allow_empty=True)
    lat, lon, alt = _header_triple(first, "lla_deg_deg_m", path)
    sigma = _header_triple(first, "sigma_ned_m", path)
    if min(sigma) <= 0:
        raise ValueError(f"{path}: sigma_ned_m = {sigma}: expected 3 numbers > 0")
    lla = np.array([np.radians(lat), np.radians(lon), alt])
    return MarkData(a[:, 0], lla, tuple(sigma), lever)


def _write_rows(path, comment: str, header: list[str], a: Array, fmt=None) -> None:
    def write(fh):
        fh.write(comment + "\n")
        np.savetxt(fh, a, delimiter=",", header=",".join(header), comments="", fmt=fmt or "%.6f")

    atomic_write(path, write)


def _read_rows(
    path, names: Sequence[str], allow_empty: bool = False, positive: Sequence[str] = ()
) -> tuple[str, tuple[float, float, float], Array]:
    """Return an aiding log's first line, the lever arm it names and its columns ``names``.

    The rows (k, len(names)) by :func:`ins.io.read_table`: a bad value is named by its
    column and line, as in the IMU log; so is one of a ``positive`` column (a sigma) <= 0.
    """
    first = read_text(path).partition("\n")[0].rstrip("\r")
    if not first.startswith("# lever_b_m = "):
        raise ValueError(f"{path}: expected a first line '# lever_b_m = [x, y, z]'")
    lever = _header_triple(first, "lever_b_m", path)
    tab, lines, _ = read_table(path, names, allow_empty=allow_empty)
    for n in positive:
        bad = np.flatnonzero(tab[n] <= 0.0)
        if bad.size:
            raise ValueError(
                f"{path}: column {n} is {tab[n][bad[0]]:g} at line {lines[bad[0]]}: "
                "expected a sigma > 0"
            )
    return first, lever, np.column_stack([tab[n] for n in names]).reshape(-1, len(names))


def _header_value(first: str, name: str) -> str | None:
    """Return the text of ``name = ...`` in a log's first line, up to a ';' (None: absent)."""
    if f"{name} =" not in first:
        return None
    return first.split(f"{name} =", 1)[1].split(";", 1)[0].strip()


def _header_number(first: str, name: str, path) -> float:
    """Return the finite number ``name = x`` of an aiding log's first line (absent: 0)."""
    text = _header_value(first, name)
    try:
        val = 0.0 if text is None else float(text)
    except ValueError:
        val = math.nan
    if not math.isfinite(val):
        raise ValueError(f"{path}: {name} = {text}: expected a finite number")
    return val


def _header_triple(first: str, name: str, path) -> tuple[float, float, float]:
    """Return the three finite numbers ``name = [a, b, c]`` of an aiding log's first line."""
    text = _header_value(first, name)
    if text is None:
        raise ValueError(f"{path}: expected '{name} = [a, b, c]' in the first line")
    vals = [float(v) for v in text.strip("[]").split(",")]
    if len(vals) != 3 or not all(np.isfinite(vals)):
        raise ValueError(f"{path}: {name} = {text}: expected 3 finite numbers")
    return vals[0], vals[1], vals[2]

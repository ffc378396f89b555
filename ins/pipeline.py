"""The navigation pipeline: alignment, calibration, mechanization and aiding, on one IMU log.

This is what ``insbench nav`` and ``insbench trial`` run; it needs only the samples, their
kind and rate, the initial position, and the IMU error model (for the predicted sigmas
and the filter tuning), so it runs on any IMU log.

Steps:

1. **Alignment** over a static window at the start of the log (``align = "static:S"``):
   roll and pitch from the mean specific force (eq. 2-4), yaw by gyrocompassing (eq. 5-7)
   or from a known heading. ``align = "given"`` takes the whole initial attitude from
   :class:`InitialConditions` (the bench's "truth" alignment).
2. **Calibration** (``calibrate = "static:S"``): the warm-up model (eq. 1) is fitted by
   Levenberg-Marquardt to each axis of the static window, with gravity and the Earth rate
   removed at the aligned attitude; an axis whose time constant the window cannot resolve
   is modelled as a constant bias. The compensation is subtracted from every sample.
3. **Mechanization** (eq. 13-15) from the end of the alignment window ... or, with aids,
   the 15-state error-state filter (eq. 16-19) around it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ins import align as align_mod
from ins import attitude, calibrate, strapdown
from ins.errors import NavigationDiverged
from ins.imu_model import ImuErrorModel

Array = NDArray[np.float64]
#: The fewest samples a static alignment and calibration window may hold (the warm-up fit's
#: four parameters' worth).
MIN_STATIC_SAMPLES = 4


def require_finite(
    sol: strapdown.NavSolution, aids: str, heading_sigma: ArrayLike | None = None
) -> None:
    """Raise :class:`NavigationDiverged` at the first row of ``sol`` that is not finite.

    ``heading_sigma`` (rad, a row per row of ``sol``): the filter's heading 1-sigma, whose
    median over the 10 s before that row the error reports.
    """
    rows = np.column_stack([sol.lat, sol.lon, sol.alt, sol.v_n, sol.q_nb])
    bad = ~np.isfinite(rows).all(axis=1)
    if not bad.any():
        return
    t_bad = float(sol.t[np.argmax(bad)])
    sigma_deg = None
    if heading_sigma is not None:
        h = np.asarray(heading_sigma, float).reshape(sol.t.size)
        before = (sol.t >= t_bad - 10.0) & (sol.t < t_bad) & np.isfinite(h)
        if before.any():
            sigma_deg = float(np.degrees(np.median(h[before])))
    raise NavigationDiverged(t_bad, aids, sigma_deg)


@dataclass(frozen=True)
class NavOptions:
    """Options of one navigation run (parsed from strings by :func:`parse_options`)."""

    align_s: float = 15.0
    align_given: bool = False
    yaw: str = "gyrocompass"  # "gyrocompass" | "known"
    calibrate_s: float = 15.0  # 0: no calibration
    aids: str = "none"
    vertical: str = "damped"
    #: group delay of each channel (gyro x, y, z, accelerometer x, y, z) behind true time,
    #: s: the sensor's own bandwidth plus an anti-alias filter. Each channel is advanced by
    #: its delay (:func:`advance_channels`) before navigation, so the solution is in true
    #: time on the log's stamps and gyro and accelerometer meet each other and the aids.
    imu_delay_s: tuple[float, ...] = (0.0,) * 6
    #: run the paper's pre-filter (eq. 9-12) on every axis with the calibrated warm-up model,
    #: instead of subtracting the warm-up curve alone (needs a calibration)
    prefilter: bool = False


@dataclass(frozen=True)
class InitialConditions:
    """What is known at the start: position (rad, rad, m); optionally yaw or the whole attitude."""

    lat: float
    lon: float
    alt: float
    yaw: float | None = None
    sigma_yaw: float = np.deg2rad(1.0)
    sigma_pos_m: float = 0.01  #: 1-sigma of the initial position per axis (a surveyed mark)
    q_nb: Array | None = None
    v_n: Array = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class NavRun:
    """Everything one navigation run produced."""

    solution: strapdown.NavSolution
    alignment: align_mod.Alignment | None
    calibration: calibrate.ImuCalibration | None
    t_start: float
    extras: dict[str, Any] = field(default_factory=dict)
    init: InitialConditions | None = None

    def summary(self) -> dict[str, Any]:
        """Plain-data description of the start, alignment and calibration, for metrics.json."""
        out: dict[str, Any] = {"t_nav_start_s": self.t_start}
        if self.init is not None:
            i = self.init
            out["initial"] = {
                "lat_deg": float(np.rad2deg(i.lat)),
                "lon_deg": float(np.rad2deg(i.lon)),
                "alt_m": float(i.alt),
                "yaw_deg": None if i.yaw is None else float(np.rad2deg(i.yaw)),
                "sigma_yaw_deg": float(np.rad2deg(i.sigma_yaw)),
                "sigma_pos_m": float(i.sigma_pos_m),
            }
        a = self.alignment
        if a is not None:
            out["alignment"] = {
                "method": a.method,
                "usable": a.usable,
                "reason": a.reason,
                "roll_deg": np.rad2deg(a.roll),
                "pitch_deg": np.rad2deg(a.pitch),
                "yaw_deg": np.rad2deg(a.yaw),
                "sigma_roll_deg": np.rad2deg(a.sigma_roll),
                "sigma_pitch_deg": np.rad2deg(a.sigma_pitch),
                "sigma_yaw_deg": np.rad2deg(a.sigma_yaw),
            }
        c = self.calibration
        if c is not None:
            out["calibration"] = {
                name: [
                    {"c1": f.c1, "c2": f.c2, "tau_s": f.tau, "resolved": f.resolved, "rms": f.rms}
                    for f in comp.fits
                ]
                for name, comp in (("gyro_rad_s", c.gyro), ("accel_m_s2", c.accel))
            }
        return out


def _window_spec(text: str, key: str, other: str = "none") -> float:
    """Seconds of a ``static:S`` spec ("none" is 0).

    ``key`` and ``other`` (what else the option takes) go into the error.
    """
    if text == "none":
        return 0.0
    kind, _, sec = text.partition(":")
    try:
        val = float(sec)
    except ValueError:
        val = -1.0
    if kind != "static" or not val > 0:
        raise ValueError(f"{key} = {text!r}: expected static:SECONDS (SECONDS > 0), or {other}")
    return val


def _prefiltered(
    t: Array,
    gyro: Array,
    accel: Array,
    cal: calibrate.ImuCalibration,
    error_model: ImuErrorModel,
    rate_hz: float,
    missing: Array | None = None,
) -> tuple[Array, Array]:
    """Return the samples less the pre-filter's bias estimate (eq. 9-12), axis by axis.

    ``missing`` (n,): samples put back for dropped ones, which the pre-filter predicts
    through without an update.
    """
    from ins import prefilter

    dt = 1.0 / rate_hz
    out = []
    for name, comp, z in (("gyro", cal.gyro, gyro), ("accel", cal.accel, accel)):
        t0_on = float(t[0] - comp.t0)
        cols = [
            prefilter.prefilter_from_fit(
                z[:, k], dt, fit, error_model, name, k, t0_on, missing
            ).compensated
            for k, fit in enumerate(comp.fits)
        ]
        out.append(np.column_stack(cols))
    return out[0], out[1]


def parse_options(
    align: str,
    calibrate: str,
    aids: str,
    vertical: str,
    yaw: str,
    imu_delay_s: float | Sequence[float] = 0.0,
    prefilter: bool = False,
    *,
    prefix: str = "",
) -> NavOptions:
    """Options from their command-line strings; errors name the option.

    ``prefix`` is put before each option's name in an error, as the caller spells it
    (``"nav."`` for a scenario's keys, ``"--"`` for command-line flags).
    """
    p = prefix
    if vertical not in strapdown.VERTICAL_MODES:
        raise ValueError(f"{p}vertical = {vertical!r}: expected one of free, damped, hold")
    if yaw not in ("gyrocompass", "known"):
        raise ValueError(f"yaw = {yaw!r}: expected gyrocompass or known")
    given = align in ("truth", "given")
    align_s = 0.0 if given else _window_spec(align, f"{p}align", "truth")
    if not given and align_s == 0.0:
        raise ValueError(f"{p}align = {align!r}: expected static:SECONDS, or truth")
    cal_s = _window_spec(calibrate, f"{p}calibrate")
    if prefilter and cal_s == 0.0:
        raise ValueError(
            f"{p}prefilter = True: expected a calibration window ({p}calibrate = static:SECONDS)"
        )
    return NavOptions(align_s, given, yaw, cal_s, aids, vertical, channel_delays(imu_delay_s),
                      prefilter)  # fmt: skip


def channel_delays(delay_s: float | Sequence[float]) -> tuple[float, ...]:
    """Six per-channel delays (s) from one number (all channels) or six; each finite, >= 0."""
    d = np.atleast_1d(np.asarray(delay_s, dtype=float)).reshape(-1)
    if d.size == 1:
        d = np.repeat(d, 6)
    if d.size != 6 or not np.all(np.isfinite(d)) or np.any(d < 0):
        raise ValueError(
            f"imu_delay_s = {delay_s!r}: expected one number >= 0 or six "
            "(gyro x, y, z, accelerometer x, y, z)"
        )
    return tuple(float(x) for x in d)


def interpolated_noise(
    model: ImuErrorModel, delay_s: Sequence[float], t: ArrayLike, rho: ArrayLike | None = None
) -> ImuErrorModel:
    """Return the error model of :func:`advance_channels`' output (its per-sample noise).

    Interpolating at fraction ``a`` between two samples whose noise has neighbour
    correlation ``rho`` (6,) (default 0: independent) scales its variance by
    ``(1 - a)^2 + a^2 + 2 a (1 - a) rho``; the density, which sets what a longer mean
    sees, is unchanged.
    """
    t = np.asarray(t, dtype=float)
    if t.size < 2 or not any(delay_s):
        return model
    dt = float(np.median(np.diff(t)))
    a = np.asarray(delay_s, dtype=float) / dt % 1.0
    r = np.zeros(6) if rho is None else np.clip(np.asarray(rho, dtype=float), -1.0, 1.0)
    k = np.sqrt((1.0 - a) ** 2 + a**2 + 2.0 * a * (1.0 - a) * r)
    g, f = (np.asarray(x, dtype=float) for x in model.sample_sigmas(dt))
    return replace(
        model,
        gyro_sample_sigma_rad_s=tuple((g * k[:3]).tolist()),
        accel_sample_sigma_m_s2=tuple((f * k[3:]).tolist()),
    )


def advance_channels(
    t: ArrayLike, gyro: ArrayLike, accel: ArrayLike, delay_s: Sequence[float]
) -> tuple[Array, Array]:
    """Advance each channel by its delay: ``x_c(t_k + d_c)`` by linear interpolation.

    ``t`` (n,) s, evenly spaced; ``gyro``/``accel`` (n, 3); ``delay_s`` (6,) s. A channel
    that lags true time by ``d_c`` (a low-pass's group delay at low frequency) then meets
    true time at the log's own stamps; the last ``d_c`` of the log hold the final sample.
    Interpolation between neighbouring samples is exact for motion well below the
    sample rate (the car: below 2 Hz at 20 Hz).
    """
    t = np.asarray(t, dtype=float)
    data = np.hstack([np.asarray(gyro, dtype=float), np.asarray(accel, dtype=float)])
    n = t.size
    if n < 2 or not any(delay_s):
        return data[:, :3].copy(), data[:, 3:].copy()
    dt = float(np.median(np.diff(t)))
    k = np.arange(n, dtype=float)
    for c, d in enumerate(delay_s):
        if d > 0:
            data[:, c] = np.interp(k + d / dt, k, data[:, c])
    return data[:, :3], data[:, 3:]


def check_inputs(
    t: ArrayLike, gyro: ArrayLike, accel: ArrayLike, kind: str, rate_hz: float,
    init: InitialConditions,
) -> tuple[Array, Array, Array]:
    """Check :func:`navigate`'s inputs and return ``t``, ``gyro``, ``accel`` as float arrays.

    A log read by :mod:`ins.io` passes; a script's own arrays get the error that the reader
    would give, not a numpy one or a divergence later: shapes, finite samples, stamps that
    increase, ``rate_hz`` against the median interval (10 %), and the initial position in
    radians (a latitude of 37.28 is degrees).
    """  # fmt: skip
    t = np.asarray(t, dtype=float)
    gyro, accel = np.asarray(gyro, dtype=float), np.asarray(accel, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t has shape {t.shape}: expected (n,), n >= 2")
    for name, a in (("gyro", gyro), ("accel", accel)):
        if a.shape != (t.size, 3):
            raise ValueError(f"{name} has shape {a.shape}: expected ({t.size}, 3), as t")
        bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"{name} is not finite at sample {i} (t = {t[i]:.9g} s): {a[i]}")
    if kind not in strapdown.KINDS:
        raise ValueError(f"kind = {kind!r}: expected one of {', '.join(strapdown.KINDS)}")
    from ins.io import validate_time

    validate_time(t, "t", uniform=False)  # finite, strictly increasing, as a reader checks
    step = float(np.median(np.diff(t)))
    if not (np.isfinite(rate_hz) and rate_hz > 0 and abs(step * rate_hz - 1.0) <= 0.1):
        raise ValueError(
            f"rate_hz = {rate_hz!r}: expected the log's rate, {1.0 / step:.6g} Hz from its "
            "median interval (within 10 %)"
        )
    for name, v, lim in (("lat", init.lat, np.pi / 2), ("lon", init.lon, 2 * np.pi)):
        if not (np.isfinite(v) and abs(v) < lim):
            raise ValueError(
                f"init.{name} = {v!r}: expected radians, |{name}| < {lim:.6g} "
                "(degrees? np.radians)"
            )
    if not (np.isfinite(init.alt) and -1.0e4 <= init.alt <= 1.0e5):
        raise ValueError(f"init.alt = {init.alt!r}: expected a height in [-10000, 100000] m")
    if init.yaw is not None and not (np.isfinite(init.yaw) and abs(init.yaw) <= 2 * np.pi):
        raise ValueError(
            f"init.yaw = {init.yaw!r}: expected radians, |yaw| <= {2 * np.pi:.6g} (degrees? "
            "np.radians)"
        )
    if not (np.isfinite(init.sigma_yaw) and 0.0 <= init.sigma_yaw <= np.pi):
        raise ValueError(f"init.sigma_yaw = {init.sigma_yaw!r}: expected radians in [0, pi]")
    if not (np.isfinite(init.sigma_pos_m) and init.sigma_pos_m >= 0.0):
        raise ValueError(f"init.sigma_pos_m = {init.sigma_pos_m!r}: expected a number >= 0 (m)")
    for name, given, n in (("v_n", init.v_n, 3), ("q_nb", init.q_nb, 4)):
        vec = None if given is None else np.asarray(given, float)
        if vec is not None and (vec.shape != (n,) or not np.isfinite(vec).all()):
            raise ValueError(f"init.{name} = {given!r}: expected {n} finite numbers")
    if init.q_nb is not None and abs(np.linalg.norm(init.q_nb) - 1.0) > 1e-6:
        raise ValueError(
            f"init.q_nb = {init.q_nb!r}: expected a unit quaternion [w, x, y, z] (norm "
            f"{np.linalg.norm(init.q_nb):.9g})"
        )
    return t, gyro, accel


def navigate(
    t: Array,
    gyro: Array,
    accel: Array,
    *,
    kind: str,
    rate_hz: float,
    init: InitialConditions,
    error_model: ImuErrorModel,
    options: NavOptions,
    aux: dict[str, Any] | None = None,
    filled: ArrayLike | None = None,
) -> NavRun:
    """Run the pipeline on samples ``t`` (n,), ``gyro`` (n, 3) rad/s, ``accel`` (n, 3) m/s^2.

    The log is assumed to start at rest for ``max(align_s, calibrate_s)`` seconds. The
    navigation solution starts at the end of that window, from the initial position at
    rest, and is returned from there on (one row per sample). ``filled`` (n,) bool marks
    samples put back for dropped ones (``ins.io.ImuLog.filled``): the navigation coasts
    over them; the alignment, the calibration, the noise correlation measured at the start,
    the standstill detector and the rest noise leave them out, and the pre-filter predicts
    through them.
    """
    t, gyro, accel = check_inputs(t, gyro, accel, kind, rate_hz, init)
    if aux:
        from ins.aids import check_aux  # the aided filter's module: imported where it runs

        check_aux(aux)
    fill = None if filled is None else np.asarray(filled, bool).reshape(t.size)
    measured = np.ones(t.size, bool) if fill is None else ~fill  # the samples that are data
    delays = channel_delays(options.imu_delay_s)
    rho = None
    if not options.align_given and t.size > 2:
        # neighbour correlation of the samples' noise, from the static start
        static_s = max(options.align_s, options.calibrate_s)
        raw = np.hstack([np.asarray(gyro, float), np.asarray(accel, float)])
        k = t <= t[0] + static_s
        still = raw[k]
        real = measured[k]
        if real.sum() > 10:
            x = (still - still[real].mean(axis=0)) * real[:, None]
            pair = real[1:] & real[:-1]  # neighbours both sampled, neither filled
            rho = np.sum((x[1:] * x[:-1])[pair], axis=0) / np.maximum(np.sum(x * x, axis=0), 1e-300)
    gyro, accel = advance_channels(t, gyro, accel, delays)
    error_model = interpolated_noise(error_model, delays, t, rho)
    t_first = float(t[0]) if kind == "point" else float(t[0] - 1.0 / rate_hz)
    static_s = 0.0 if options.align_given else max(options.align_s, options.calibrate_s)
    t_start = t_first + static_s
    held = int(np.count_nonzero(t <= t_start + 1e-9))
    if static_s > 0 and held < MIN_STATIC_SAMPLES:
        # Else the calibration's "warm-up fit: 1 samples" (a log in ms read as s: 0.02 Hz).
        raise ValueError(
            f"the static window ({static_s:g} s: align {options.align_s:g} s, calibrate "
            f"{options.calibrate_s:g} s) holds {held} sample{'s' if held != 1 else ''} at the "
            f"log's {rate_hz:.6g} Hz: expected at least {MIN_STATIC_SAMPLES} "
            + ("(the stamps in another unit than s?)" if rate_hz < 1.0 else "(a longer window)")
        )
    if t.size < 2 or t[-1] <= t_start + 1e-9:
        raise ValueError(
            f"the log ends {t[-1] - t_first if t.size else 0.0:.2f} s after its start, within its "
            f"static window (align {options.align_s:g} s, calibrate {options.calibrate_s:g} s): "
            "expected samples to navigate after it"
        )
    alignment = None
    cal = None
    if options.align_given:
        if init.q_nb is None:
            raise ValueError("align = truth: the initial attitude q_nb must be given")
        q0 = np.asarray(init.q_nb, dtype=float)
        rpy = attitude.euler_from_quat(q0)
    else:
        w = (t > t_first) & (t <= t_first + options.align_s + 1e-9)
        if kind == "point":
            w = (t >= t_first) & (t <= t_first + options.align_s + 1e-9)
        w &= measured  # a put-back sample is no evidence
        if options.yaw == "known":
            if init.yaw is None:
                raise ValueError("yaw = known: an initial yaw must be given (--init-yaw-deg)")
            alignment = align_mod.align_known_heading(
                accel[w],
                init.yaw,
                init.sigma_yaw,
                init.lat,
                error_model=error_model,
                rate_hz=rate_hz,
                alt=init.alt,
                gyro=gyro[w],
            )
        else:
            alignment = align_mod.coarse_align(
                gyro[w], accel[w], init.lat, error_model=error_model, rate_hz=rate_hz, alt=init.alt
            )
        rpy = alignment.rpy
        q0 = alignment.q_nb
    if options.calibrate_s > 0 and not options.align_given:
        w = (t >= t_first) & (t <= t_first + options.calibrate_s + 1e-9) & measured
        cal = calibrate.calibrate_static(
            t[w],
            gyro[w],
            accel[w],
            lat=init.lat,
            roll=rpy[0],
            pitch=rpy[1],
            yaw=rpy[2],
            alt=init.alt,
            t0=t_first,
            unresolved="constant",
        )
        if options.prefilter:
            gyro, accel = _prefiltered(t, gyro, accel, cal, error_model, rate_hz, fill)
        else:
            gyro, accel = cal.apply(t, gyro, accel)
    # Samples after the start of navigation (the sample at t_start itself starts a point log).
    sel = t >= t_start - 1e-9 if kind == "point" else t > t_start + 1e-9
    tn, gn, an = t[sel], gyro[sel], accel[sel]
    extras: dict[str, Any] = {}
    if options.aids.strip() in ("", "none"):
        sol = strapdown.integrate(
            tn,
            gn,
            an,
            init.lat,
            init.lon,
            init.alt,
            init.v_n,
            q0,
            t0=t_start if kind == "interval_mean" else None,
            kind=kind,
            vertical=options.vertical,
            h_ref=init.alt,
        )
    else:
        from ins import aids as aided  # the error-state filter with aids

        sol, extras = aided.run(
            tn,
            gn,
            an,
            kind=kind,
            rate_hz=rate_hz,
            t0=t_start,
            init=init,
            q0=q0,
            alignment=alignment,
            error_model=error_model,
            options=options,
            aux=aux or {},
            calibrated=cal is not None,
            filled=None if fill is None else fill[sel],
        )
    heading = None  # an aided run's heading sigma, which may say why it diverged
    if "result" in extras:
        from ins.errorstate import STATE_LABELS

        heading = extras["result"].sigma[:, STATE_LABELS.index("psi_d_rad")]
    require_finite(sol, options.aids, heading)
    return NavRun(sol, alignment, cal, t_start, extras, init)

"""Scenarios: the whole configuration of a trial, as frozen dataclasses loaded from TOML.

A scenario is a shipped name (``bench/scenarios/NAME.toml``) or a path to a user TOML.
Keys missing from the file take the defaults below; unknown keys are errors. Command-line
``--set section.key=value`` overrides are applied before validation.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench.config import (
    ConfigError,
    apply_overrides,
    from_dict,
    load_toml,
    param,
    steps_per_sample,
)
from bench.gnss import GnssConfig
from bench.odometer import OdometerConfig

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
#: The longest drive a trial records, in physics steps (4 h at the 2 ms step). A drive keeps
#: every step's state (``bench.sim.DriveSim``): about 0.9 kB a step, 1.7 GB an hour at 2 ms.
MAX_DRIVE_STEPS = 7_200_000
#: The most cells of the lawn's height field (the 1000 m course at the default 0.1 m has
#: 8.8e7, and takes 2.3 GB to build).
MAX_GROUND_CELLS = 200_000_000


@dataclass(frozen=True)
class SiteConfig:
    """Geodetic site of the lawn's start mark (default: Ajou University, Suwon)."""

    lat_deg: float = param(
        37.2833, "geodetic latitude of the start mark", unit="deg", ge=-89.0, le=89.0
    )
    lon_deg: float = param(127.0443, "longitude of the start mark", unit="deg", ge=-180.0, le=180.0)
    alt_m: float = param(
        50.0, "ellipsoidal height of the lawn surface", unit="m", ge=-500.0, le=9000.0
    )


@dataclass(frozen=True)
class CourseConfig:
    """The triangular lawn: an equilateral triangle with rounded corners."""

    side_m: float = param(
        40.0, "side length of the equilateral triangle", unit="m", gt=0.0, le=1000.0
    )
    corner_radius_m: float = param(6.0, "radius of the rounded corners", unit="m", gt=0.0)
    direction: str = param("ccw", "driving direction seen from above", choices=("ccw", "cw"))
    heading_deg: float = param(
        0.0, "direction of the first leg, clockwise from north", unit="deg", ge=-360.0, le=360.0
    )

    def validate(self) -> None:
        """Check that the corners fit on the sides."""
        # A rounded corner of radius r on a 60 deg apex uses r*tan(60 deg) = r*sqrt(3) of each side.
        if 2.0 * self.corner_radius_m * 3.0**0.5 >= self.side_m:
            raise ConfigError(
                "course.corner_radius_m",
                self.corner_radius_m,
                f"< side_m/(2 sqrt 3) = {self.side_m / 12**0.5:g}",
            )


@dataclass(frozen=True)
class DriveConfig:
    """The speed profile of the drive."""

    standstill_s: float = param(
        15.0, "standstill at the start (calibration and alignment)", unit="s", ge=0.0
    )
    laps: int = param(3, "laps of the triangle (0: stay at rest)", ge=0, le=100)
    cruise_speed_mps: float = param(
        4.0, "target speed on the straights", unit="m/s", gt=0.0, le=20.0
    )
    corner_speed_mps: float = param(
        2.5, "target speed through the corners", unit="m/s", gt=0.0, le=20.0
    )
    corner_stop_s: float = param(
        0.0, "stop at each corner apex for this long (0: no stop)", unit="s", ge=0.0
    )
    final_standstill_s: float = param(10.0, "standstill after the final stop", unit="s", ge=0.0)
    accel_mps2: float = param(
        1.0, "planned longitudinal acceleration", unit="m/s^2", gt=0.0, le=5.0
    )
    decel_mps2: float = param(
        1.0, "planned longitudinal deceleration", unit="m/s^2", gt=0.0, le=8.0
    )
    smoothing_s: float = param(
        1.0, "acceleration ramp time (jerk limit = accel / smoothing_s)", unit="s", gt=0.0, le=10.0
    )
    settle_s: float = param(
        1.0, "after a stop: braking and settling before the rest counts", unit="s", ge=0.0, le=10.0
    )


@dataclass(frozen=True)
class DriverConfig:
    """Closed-loop driver: pure pursuit steering and PI speed control on ground truth."""

    control_rate_hz: float = param(50.0, "control update rate", unit="Hz", gt=0.0, le=500.0)
    lookahead_min_m: float = param(2.5, "minimum pure-pursuit look-ahead", unit="m", gt=0.0)
    lookahead_time_s: float = param(0.6, "look-ahead per unit speed", unit="s", ge=0.0)
    speed_kp: float = param(2.0, "speed loop proportional gain (normalised torque per m/s)", ge=0.0)
    speed_ki: float = param(
        1.0, "speed loop integral gain: normalised torque per m of arc-length error", ge=0.0
    )
    steer_timeconst_s: float = param(0.1, "steering actuator first-order lag", unit="s", gt=0.0)
    drive_timeconst_s: float = param(0.1, "drive/brake torque first-order lag", unit="s", gt=0.0)


@dataclass(frozen=True)
class SurfaceConfig:
    """The lawn's ground: a height field with small random roughness."""

    roughness_m: float = param(
        0.003, "rms height of the ground roughness (0: flat)", unit="m", ge=0.0, le=0.05
    )
    correlation_m: float = param(
        0.3, "horizontal correlation length of the roughness", unit="m", gt=0.0, le=100.0
    )
    resolution_m: float = param(0.1, "height-field grid spacing", unit="m", gt=0.0, le=1.0)


@dataclass(frozen=True)
class SimConfig:
    """Physics integration."""

    timestep_s: float = param(0.002, "MuJoCo physics step", unit="s", gt=0.0, le=0.01)
    truth_rate_hz: float = param(20.0, "rate of truth.csv rows", unit="Hz", gt=0.0)


@dataclass(frozen=True)
class SensorConfig:
    """Which IMU profile feeds the trial (``bench/profiles/NAME.toml`` or a path)."""

    profile: str = param("paper", "sensor profile name or TOML path")
    temperature_c: float = param(
        25.0, "ambient temperature at turn-on", unit="degC", ge=-40.0, le=85.0
    )
    temperature_rise_c: float = param(
        0.0,
        "temperature rise over the run (first-order, 10 min time constant)",
        unit="degC",
        ge=-50.0,
        le=50.0,
    )


@dataclass(frozen=True)
class NavConfig:
    """How ``insbench trial`` runs the INS on the samples it emits.

    The INS starts at the surveyed start mark (the site) at rest. Roll and pitch come from
    the accelerometers over the ``align`` window; yaw comes from ``yaw``: ``heading`` is the
    surveyed heading of the car on the first leg, given with ``heading_sigma_deg`` (the bench
    draws the survey's error from that sigma, as it draws ``start_sigma_m`` for the position),
    ``gyrocompass`` is the paper's gyrocompassing (unusable with its gyros, and reported so),
    ``truth`` copies the true attitude (for checks of the mechanization).
    """

    align: str = param(
        "static:15", "alignment window: static:SECONDS, or truth (copy the true state)"
    )
    yaw: str = param("heading", "yaw source", choices=("heading", "gyrocompass", "truth"))
    heading_sigma_deg: float = param(
        1.0, "1 sigma of the surveyed heading", unit="deg", gt=0.0, le=180.0
    )
    start_sigma_m: float = param(
        0.01, "1 sigma per axis of the surveyed start position", unit="m", ge=0.0, le=10.0
    )
    calibrate: str = param("static:15", "bias calibration window: static:SECONDS or none")
    prefilter: bool = param(
        False, "run the paper's pre-filter (eq. 9-12) on the calibrated samples"
    )
    aids: str = param("none", "aid set: none, paper, zupt, nhc, odo, gnss, mark, or a+b+c")
    error_model: str = param(
        "", "sensor profile whose error model the filter assumes, a name or a TOML path ('': "
        "the sensor's own): a filter told another IMU than the one it gets (the samples' "
        "delays and the trial's imu.json stay the sensor's)",
    )  # fmt: skip
    vertical: str = param(
        "damped", "vertical channel: free, damped or hold", choices=("free", "damped", "hold")
    )
    estimate_scale_factors: str = param(
        "none",
        "IMU scale factors the filter estimates instead of only considering them: none or a "
        "'+'-list of gx, gy, gz, ax, ay, az",
    )
    estimate_aid_params: str = param(
        "none",
        "aid-model parameters the filter estimates (the car's calibration, off: exact): none "
        "or a '+'-list of nhc_x, nhc_slip, odo_y, odo_turn",
    )

    odometer_noise: str = param(
        "ticks",
        "the odometer speeds' noise model: ticks (the encoder's rounding, which neighbouring "
        "readings share, estimated, and the tyres' rolling error as a Gauss-Markov error) "
        "or white (the speed's sigma as white noise)",
        choices=("ticks", "white"),
    )
    second_order: str = param(
        "mean",
        "the NHC's and the odometer's second-order terms in the heading error: off (linear), "
        "mean (their expected value), full (also their variance, Gelb's truncated "
        "second-order filter) or arc (the mean, with the velocity error across the track "
        "taken as a turn of the velocity)",
    )
    # The aids' sigmas and spacing: what the bench car does at its constraints, measured
    # (bench.odometer.constraint_stats; the reasons are in bench.trial.aiding_data), so that
    # an experiment can change them without touching the code.
    zupt_sigma_m_s: float = param(
        3.5e-5, "ZUPT sigma per axis: the settled car's velocity at the stamps", unit="m/s",
        gt=0.0,
    )
    zupt_interval_s: float = param(
        0.4, "time between ZUPTs at a standstill (0: every sample)", unit="s", ge=0.0
    )
    zupt_settle_sigma_m_s: float = param(
        1.5e-4, "ZUPT sigma added at a stop's start, decaying over zupt_settle_tau_s, in "
        "quadrature: the car settling on its springs (0: off)", unit="m/s", ge=0.0,
    )  # fmt: skip
    zupt_settle_tau_s: float = param(
        0.55, "decay time of the settling ZUPT sigma", unit="s", gt=0.0
    )
    detector_window_s: float = param(
        1.0, "the standstill detector's centred window (ZUPT, ZARU, the rest noise and "
        "offsets): shorter calls a stop sooner after the car stops", unit="s", gt=0.0,
    )  # fmt: skip
    nhc_sigma_m_s: tuple[float, float] = param(
        (0.007, 0.0055),
        "NHC sigma at the rear contact, lateral and vertical (the vertical grows with the "
        "speed by nhc_sigma_per_speed)", unit="m/s", gt=0.0,
    )  # fmt: skip
    nhc_sigma_per_speed: tuple[float, float] = param(
        (0.0, 0.006), "growth of the NHC sigmas with the forward speed, lateral and vertical",
        unit="(m/s)/(m/s)", ge=0.0,
    )  # fmt: skip
    nhc_sigma_per_rate: tuple[float, float] = param(
        (0.0, 0.0),
        "growth of the NHC sigmas with the body's roll rate (lateral) and pitch rate (vertical), "
        "added in quadrature: the body rocks on its springs and moves the NHC point over its "
        "contact", unit="(m/s)/(rad/s)", ge=0.0,
    )  # fmt: skip
    nhc_interval_s: float = param(
        0.4, "time between NHC updates while moving (0: every sample)", unit="s", ge=0.0
    )
    nhc_stopped_sigma_m_s: float = param(
        0.0, "lateral NHC sigma where the odometer says the wheels stand and no standstill "
        "is detected (a stop's first second; 0: off, the moving sigma there too)", unit="m/s",
        ge=0.0,
    )  # fmt: skip

    def validate(self) -> None:
        """Check the aid set, the estimated parameters, the second order, the error model."""
        from ins.aids import (
            AID_PARAMS,
            AIDS,
            SCALE_FACTORS,
            SECOND_ORDER,
            parse_aid_params,
            parse_aids,
            parse_scale_factors,
            second_order_weights,
        )

        for key, parse, expected in (
            ("aids", parse_aids, f"none or a '+'-list of distinct {', '.join(AIDS)}"),
            ("estimate_scale_factors", parse_scale_factors,
             f"none or a '+'-list of distinct {', '.join(SCALE_FACTORS)}"),
            ("estimate_aid_params", parse_aid_params,
             f"none or a '+'-list of distinct {', '.join(AID_PARAMS)}"),
            ("second_order", second_order_weights, f"one of {', '.join(SECOND_ORDER)}"),
        ):  # fmt: skip
            try:
                parse(getattr(self, key))
            except ValueError:
                raise ConfigError(f"nav.{key}", getattr(self, key), expected) from None
        if self.error_model:
            from bench.sensors.profile import profile_names, profile_path

            if profile_path(self.error_model) is None:
                raise ConfigError("nav.error_model", self.error_model,
                                  "'' (the sensor's own), one of "
                                  f"{', '.join(profile_names())} or a TOML path")  # fmt: skip
        # the windows and the pre-filter, by the navigation's own checks, here so that a bad
        # one stops before the drive
        self.options()

    def options(self) -> Any:
        """Return the navigation's options (``ins.pipeline.NavOptions``) of these keys.

        The yaw source is taken as gyrocompassing: it does not change what they accept.
        """
        from ins.pipeline import parse_options

        return parse_options(self.align, self.calibrate, self.aids, self.vertical, "gyrocompass",
                             prefilter=self.prefilter, prefix="nav.")  # fmt: skip


@dataclass(frozen=True)
class Scenario:
    """A whole trial configuration."""

    name: str = param("custom", "scenario name")
    description: str = param("", "one line saying what the scenario is for")
    site: SiteConfig = SiteConfig()
    course: CourseConfig = CourseConfig()
    drive: DriveConfig = DriveConfig()
    driver: DriverConfig = DriverConfig()
    surface: SurfaceConfig = SurfaceConfig()
    sim: SimConfig = SimConfig()
    sensor: SensorConfig = SensorConfig()
    odometer: OdometerConfig = OdometerConfig()
    gnss: GnssConfig = GnssConfig()
    nav: NavConfig = NavConfig()

    def validate(self) -> None:
        """Check the size (:meth:`check_size`), the sensor profile and the rates, on load.

        Before, a trial found them half-way, or a pool's worker did: an unknown profile, or
        the truth's rate as ``rate_hz = 7``, without its key.
        """
        from bench.sensors.profile import load_profile

        self.check_size()
        dt = self.sim.timestep_s
        # The truth's rows and the odometer's readings are taken at physics steps: a rate
        # the step does not divide put them off their stamps (an odometer at 1000 Hz on a
        # 500 Hz step read zero on every other sample, twice the speed on the rest).
        for key, rate in (("sim.truth_rate_hz", self.sim.truth_rate_hz),
                          ("odometer.rate_hz", self.odometer.rate_hz)):  # fmt: skip
            if not steps_per_sample(rate, dt):
                raise ConfigError(
                    key, rate, f"an integer divisor of the physics rate {1.0 / dt:g} Hz "
                    f"(sim.timestep_s = {dt:g})",
                )  # fmt: skip
        profile = load_profile(self.sensor.profile)
        # The temperature bias is a coefficient over the operating range; outside it the
        # profile says nothing (80 degC on the paper's C3A-02: 0.22 g of bias, and the
        # alignment refused the log as not static).
        lo = max(profile.gyro.operating_temperature_c[0], profile.accel.operating_temperature_c[0])
        hi = min(profile.gyro.operating_temperature_c[1], profile.accel.operating_temperature_c[1])
        span = f"within the {profile.name} profile's operating range {lo:g} to {hi:g} degC"
        t0, rise = self.sensor.temperature_c, self.sensor.temperature_rise_c
        if not lo <= t0 <= hi:
            raise ConfigError("sensor.temperature_c", t0, span)
        if not lo <= t0 + rise <= hi:
            raise ConfigError(
                "sensor.temperature_rise_c", rise, f"a rise that keeps temperature_c + rise = "
                f"{t0 + rise:g} degC {span}",
            )  # fmt: skip
        try:
            profile.check_rate(dt)
        except ConfigError as exc:
            raise ConfigError(
                "sim.timestep_s", dt, f"a step that suits the {profile.name} profile ({exc})"
            ) from None

    def check_size(self) -> None:
        """Refuse a drive or a ground too large to hold (:data:`MAX_DRIVE_STEPS`, ...CELLS).

        Before, ``drive.standstill_s = 1e9`` ended in numpy's allocation error (745 GiB) as
        the speed profile was built, ``surface.resolution_m = 1e-5`` in one of 153 TiB. The
        drive's length is bounded below by its rests and its laps at cruise speed; the key
        named is the one that contributes most to it.
        """
        from bench import surface
        from bench.course import Course

        course, d, dt = Course(self.course), self.drive, self.sim.timestep_s
        parts = {"standstill_s": d.standstill_s, "final_standstill_s": d.final_standstill_s}
        if d.laps > 0:
            parts["corner_stop_s"] = d.laps * len(course.corner_apex_s) * d.corner_stop_s
            parts["laps"] = d.laps * course.lap_length / d.cruise_speed_mps
        least = sum(parts.values())
        if least > MAX_DRIVE_STEPS * dt:
            key = max(parts, key=lambda k: parts[k])
            raise ConfigError(
                f"drive.{key}", getattr(d, key), f"a drive of at most {MAX_DRIVE_STEPS * dt:g} s "
                f"({MAX_DRIVE_STEPS:g} physics steps of sim.timestep_s = {dt:g} s, each kept in "
                f"memory, about 0.9 kB a step); this one plans {least:.6g} s or more",
            )  # fmt: skip
        res = self.surface.resolution_m
        nrow, ncol = surface.grid_shape(res, surface.ground_box(course.xy)[1])
        if nrow * ncol > MAX_GROUND_CELLS:
            raise ConfigError(
                "surface.resolution_m", res, f"a spacing that gives at most "
                f"{MAX_GROUND_CELLS:.3g} height-field cells; on this course ({self.course.side_m:g}"
                f" m sides) it gives {nrow} x {ncol} = {nrow * ncol:.3g}",
            )  # fmt: skip

    def check_navigation_windows(self) -> None:
        """Refuse a static window longer than the start's standstill, or than a rest's drive.

        Not on load: a drive alone (``insbench drive``, the tests' short drives) may start
        sooner. A trial's would align and calibrate on the car driving off (standstill_s = 5
        under the default 15 s windows: 1375 m of 2drms instead of tens).
        """
        opts = self.nav.options()
        for key, window in (("align", opts.align_s), ("calibrate", opts.calibrate_s)):
            if self.drive.laps > 0 and window > self.drive.standstill_s:
                raise ConfigError(
                    f"nav.{key}", getattr(self.nav, key), f"a static window within the start's "
                    f"standstill (drive.standstill_s = {self.drive.standstill_s:g} s): the car "
                    "drives off after it",
                )  # fmt: skip
        rest = self.drive.standstill_s + self.drive.final_standstill_s
        static = max(opts.align_s, opts.calibrate_s)
        if self.drive.laps == 0 and not rest > static:
            # Else found after the drive: "truth has 1 samples", or "the log ends 15.00 s
            # after its start, within its static window".
            raise ConfigError(
                "drive.final_standstill_s", self.drive.final_standstill_s, "a rest that goes "
                f"on after the static window ({static:g} s, nav.align and nav.calibrate), with "
                f"samples to navigate (drive.standstill_s + final_standstill_s = {rest:g} s)",
            )  # fmt: skip


def scenario_names() -> list[str]:
    """Names of the shipped scenarios."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def resolve_scenario_path(name_or_path: str) -> Path:
    """Path of a shipped scenario name or of a user TOML file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ConfigError("scenario", name_or_path, "an existing TOML file")
        return p
    shipped = SCENARIO_DIR / f"{name_or_path}.toml"
    if not shipped.is_file():
        raise ConfigError(
            "scenario", name_or_path, "one of " + ", ".join(scenario_names()) + " or a TOML path"
        )
    return shipped


def load_scenario(name_or_path: str, sets: tuple[str, ...] | list[str] = ()) -> Scenario:
    """Load, override and validate a scenario."""
    data: dict[str, Any] = load_toml(resolve_scenario_path(name_or_path))
    data.setdefault("name", Path(name_or_path).stem)
    return from_dict(Scenario, apply_overrides(data, list(sets)))

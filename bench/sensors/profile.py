"""Sensor profiles: a gyro triad, an accelerometer triad and the chain behind them, from TOML.

A profile (``bench/profiles/NAME.toml``) holds what the datasheets say, in their units,
the unit in every key name (``bias_offset_dps``, ``noise_rms_mg``; see :mod:`.specs` for
how each number becomes a model), plus the signal chain behind the sensors (hardware
low-pass, sample rate, A/D). It is loaded into frozen dataclasses and validated on load;
every error names the key::

    ConfigError: gyro.range_dps = (0.0, 0.0, 0.0): expected a number > 0

Per-axis keys take one number (all axes) or a list of three (x, y, z of body FRD).
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bench.config import ConfigError, from_dict, load_toml, param, steps_per_sample
from bench.sensors import stages
from bench.sensors.specs import GM_ALLAN_PEAK, AccelSpec, Channel, GyroSpec, Triple
from ins.imu_model import ImuErrorModel

PROFILE_DIR = Path(__file__).resolve().parents[1] / "profiles"

#: Time constant of the first-order temperature rise of the sensor (SensorConfig), s.
TEMPERATURE_TIME_CONSTANT_S = 600.0
#: Corner of the high-pass that extracts vibration from the true specific force, Hz.
VIBRATION_HIGHPASS_HZ = 1.0


@dataclass(frozen=True)
class OutputConfig:
    """How the IMU delivers samples."""

    kind: str = param(
        "point",
        "point: the (filtered) signal held at each stamp; interval_mean: the mean over the "
        "interval that ends at the stamp (an integrating IMU)",
        choices=("point", "interval_mean"),
    )
    rate_hz: float = param(
        20.0, "output sample rate (an integer divisor of the physics rate)", unit="Hz", gt=0.0
    )


@dataclass(frozen=True)
class FilterConfig:
    """The hardware anti-aliasing low-pass between the sensors and the A/D (Butterworth)."""

    enabled: bool = param(True, "whether the hardware low-pass is fitted")
    order: int = param(2, "Butterworth order", ge=1, le=8)
    cutoff_hz: float = param(5.0, "-3 dB cutoff", unit="Hz", gt=0.0)


@dataclass(frozen=True)
class AdcConfig:
    """The A/D converter that digitises the analog sensor outputs."""

    enabled: bool = param(True, "whether the outputs are analog voltages read by an A/D")
    bits: int = param(12, "resolution", ge=1, le=24)
    range_v: tuple[float, float] = param(
        (-5.0, 5.0), "input range (bipolar +-5 V: PCL-711)", unit="V"
    )
    gain: float = param(1.0, "programmable input gain before the converter", gt=0.0)

    def validate(self) -> None:
        """Check the range is an interval."""
        if not self.range_v[0] < self.range_v[1]:
            raise ConfigError("adc.range_v", list(self.range_v), "[low, high] with low < high")

    @property
    def lsb_v(self) -> float:
        """Input-referred step of one count, V (range / 2^bits)."""
        return (self.range_v[1] - self.range_v[0]) / 2**self.bits


@dataclass(frozen=True)
class SensorProfile:
    """A whole IMU: gyro and accelerometer triads and the chain that samples them."""

    name: str = param("custom", "profile name")
    description: str = param("", "one line")
    reference: str = param("", "datasheet(s) the values come from")
    output: OutputConfig = OutputConfig()
    filter: FilterConfig = FilterConfig()
    adc: AdcConfig = AdcConfig()
    gyro: GyroSpec = GyroSpec()
    accel: AccelSpec = AccelSpec()

    def validate(self) -> None:
        """Check that an A/D has point samples (it samples the held analog signal)."""
        if self.adc.enabled and self.output.kind != "point":
            raise ConfigError("output.kind", self.output.kind, "'point' when adc.enabled = true")

    def check_rate(self, dt: float) -> int:
        """Check the profile against the physics step ``dt`` (s); return steps per sample."""
        if not (isinstance(dt, (int, float)) and dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt = {dt!r}: expected a physics step > 0 s")
        nyq = 0.5 / dt
        checks = []
        if self.filter.enabled:
            checks.append(("filter.cutoff_hz", self.filter.cutoff_hz))
        for sec in ("gyro", "accel"):
            spec = getattr(self, sec)
            if spec.bandwidth_order > 0:
                checks += [(f"{sec}.bandwidth_hz", b) for b in spec.bandwidth_hz]
        for key, f in checks:
            if not f < nyq:
                raise ConfigError(
                    key, f, f"< {nyq:g} Hz, the Nyquist frequency of the physics step dt = {dt:g} s"
                )
        steps = steps_per_sample(self.output.rate_hz, dt)
        if not steps:
            raise ConfigError(
                "output.rate_hz",
                self.output.rate_hz,
                f"an integer divisor of the physics rate {1 / dt:g} Hz",
            )
        return steps

    def error_model(self, dt: float = 0.002) -> ImuErrorModel:
        """Return the navigation filter's view of this profile (SI, 1 sigma; ins.imu_model).

        The white-noise density N is the low-frequency density of what the chain adds at
        the physics step ``dt`` (the quiescent noise, not the vibration noise): the sensor
        bandwidth and the hardware Butterworth have unit DC gain, so they leave N (and the
        Allan deviation at tau >> 1/bandwidth) unchanged and only remove the upper band. A
        20 Hz point sample therefore has variance ``sample_noise_var`` below ``N^2 * 20 Hz``
        (neighbouring samples are correlated); an interval mean has exactly ``N^2 * 20 Hz``.
        With an A/D (or digital resolution) the quantisation noise LSB^2/12 at the output
        rate is added to N in quadrature as white noise (exact only when the noise dithers
        the converter); the step itself is the model's ``*_quantisation_*``, for the offset
        an undithered converter holds at rest. Turn-on bias is the offset's 1-sigma; the
        deterministic warm-up transient and the temperature bias are not in the model;
        drift and correlation time
        are the Gauss-Markov parameters; scale factor is the 1-sigma error in ppm, misalignment
        the 1-sigma of each off-diagonal element of the sensing-axis matrix (rad).
        """
        out: dict[str, Triple] = {}
        for sec in ("gyro", "accel"):
            ch = getattr(self, sec).channel()
            dens = stages.white_density(ch, dt)
            q = self.quantisation_step(ch)
            dens = np.sqrt(dens**2 + q**2 / 12.0 / self.output.rate_hz)
            unit = "rad_s" if sec == "gyro" else "m_s2"
            out[f"{sec}_noise_density_{unit}_rthz"] = tuple(dens.tolist())
            out[f"{sec}_bias_turn_on_{unit}"] = tuple(ch.turn_on_sigma.tolist())
            out[f"{sec}_bias_drift_{unit}"] = tuple(ch.bias_drift.tolist())
            out[f"{sec}_bias_corr_time_s"] = tuple(ch.bias_corr_time.tolist())
            out[f"{sec}_scale_factor_ppm"] = tuple((ch.scale_factor_error * 1e6).tolist())
            out[f"{sec}_misalignment_rad"] = tuple(ch.misalignment.tolist())
            out[f"{sec}_sample_{'sigma_rad_s' if sec == 'gyro' else 'sigma_m_s2'}"] = tuple(
                self.sample_sigma(ch, dt, q).tolist()
            )
            out[f"{sec}_quantisation_{'rad_s' if sec == 'gyro' else 'm_s2'}"] = tuple(q.tolist())
        return ImuErrorModel(**out)

    def sample_sigma(self, ch: Channel, dt: float, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Std of the white noise in one output sample per axis (sensor, low-pass, A/D).

        The physics-rate white noise through the sensor's own response and the hardware
        low-pass (variance gain of the cascade), a point sample of that, plus ``q^2/12``
        of a quantisation step ``q`` (3,); an interval mean is ``N sqrt(rate)``.
        """
        if self.output.kind != "point":
            return np.sqrt(stages.white_density(ch, dt) ** 2 * self.output.rate_hz + q**2 / 12.0)
        f = self.filter
        hw = stages.butter_sos(f.order, f.cutoff_hz, dt) if f.enabled else None
        out = np.empty(3)
        sig = stages.white_sigma(ch, dt)
        for i in range(3):
            parts = [x for x in (stages.sensor_sos(ch, i, dt), hw) if x is not None]
            gain = stages.noise_gain2(np.vstack(parts)) if parts else 1.0
            out[i] = np.sqrt(sig[i] ** 2 * gain + q[i] ** 2 / 12.0)
        return out

    def quantisation_step(self, ch: Channel) -> NDArray[np.float64]:
        """Output step of one count in SI units per axis (0 without quantisation)."""
        if self.adc.enabled:
            return self.adc.lsb_v / self.adc.gain / ch.scale_factor_v
        return ch.resolution.copy()


def gauss_markov_avar(
    tau: NDArray[np.float64] | float, sigma: float, corr_time: float
) -> NDArray[np.float64]:
    """Allan variance of a first-order Gauss-Markov process (std sigma, correlation time T).

    ``sigma^2 (T/tau)^2 (2 tau/T - 3 + 4 exp(-tau/T) - exp(-2 tau/T))``; ~ 2 sigma^2 tau/(3T)
    for tau << T (rate random walk) and 2 sigma^2 T / tau for tau >> T (white).
    """
    x = np.asarray(tau, dtype=float) / corr_time
    small = x < 1e-3
    xs = np.where(small, 1.0, x)
    full = (2 * xs - 3 + 4 * np.exp(-xs) - np.exp(-2 * xs)) / xs**2
    return sigma**2 * np.where(small, 2.0 * x / 3.0 - x**2 / 2.0, full)


def model_adev(
    em: ImuErrorModel, taus: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Allan deviation of an error model, white noise plus Gauss-Markov drift: gyro, accel (T,3)."""
    taus = np.asarray(taus, dtype=float)
    res = []
    for dens, drift, tc in (
        (em.gyro_noise_density_rad_s_rthz, em.gyro_bias_drift_rad_s, em.gyro_bias_corr_time_s),
        (em.accel_noise_density_m_s2_rthz, em.accel_bias_drift_m_s2, em.accel_bias_corr_time_s),
    ):
        cols = [
            np.sqrt(dens[i] ** 2 / taus + gauss_markov_avar(taus, drift[i], tc[i]))
            for i in range(3)
        ]
        res.append(np.stack(cols, axis=-1))
    return res[0], res[1]


# ----------------------------------------------------------------------------- loading


def profile_names() -> list[str]:
    """Names of the shipped profiles."""
    return sorted(p.stem for p in PROFILE_DIR.glob("*.toml"))


def _broadcast(data: dict[str, Any]) -> dict[str, Any]:
    """Expand a single number given for a per-axis key to three equal values."""
    out = dict(data)
    for sec, cls in (("gyro", GyroSpec), ("accel", AccelSpec)):
        if not isinstance(out.get(sec), dict):
            continue
        hints = typing.get_type_hints(cls)
        table = dict(out[sec])
        for k, v in table.items():
            if hints.get(k) == Triple and isinstance(v, (int, float)) and not isinstance(v, bool):
                table[k] = [v, v, v]
        out[sec] = table
    return out


def profile_from_dict(data: dict[str, Any]) -> SensorProfile:
    """Build and validate a profile from a TOML-like mapping."""
    return from_dict(SensorProfile, _broadcast(data))


def profile_path(name_or_path: str | Path) -> Path | None:
    """Return the TOML file of a shipped profile name or a path (None: no such profile)."""
    p = Path(name_or_path)
    if not (p.suffix == ".toml" or p.exists()):
        p = PROFILE_DIR / f"{name_or_path}.toml"
    return p if p.is_file() else None


def load_profile(name_or_path: str | Path, dt: float | None = None) -> SensorProfile:
    """Load a shipped profile by name or a TOML path; with ``dt``, check it against that step."""
    p = Path(name_or_path)
    if not (p.suffix == ".toml" or p.exists()):
        shipped = profile_path(name_or_path)
        if shipped is None:
            raise ConfigError(
                "sensor.profile",
                str(name_or_path),
                "one of " + ", ".join(profile_names()) + " or a TOML path",
            )
        p = shipped
    data = load_toml(p)
    data.setdefault("name", p.stem)
    prof = profile_from_dict(data)
    if dt is not None:
        prof.check_rate(dt)
    return prof


def replace(profile: SensorProfile, **sections: dict[str, Any]) -> SensorProfile:
    """Copy ``profile`` with some keys replaced, re-validated, e.g. ``adc={"enabled": False}``."""
    from bench.config import to_dict

    data = to_dict(profile)
    for sec, values in sections.items():
        if isinstance(values, dict):
            data[sec] = {**data[sec], **values}
        else:
            data[sec] = values
    return profile_from_dict(data)


__all__ = [
    "AccelSpec",
    "AdcConfig",
    "Channel",
    "FilterConfig",
    "GM_ALLAN_PEAK",
    "GyroSpec",
    "OutputConfig",
    "SensorProfile",
    "gauss_markov_avar",
    "load_profile",
    "model_adev",
    "profile_from_dict",
    "profile_names",
    "replace",
]

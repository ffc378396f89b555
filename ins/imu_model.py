"""The IMU error model that a navigation filter is tuned from, in SI units.

A log carries it in ``imu.json`` under ``"error_model"`` (the bench writes it from the
sensor profile); for a foreign log the user supplies the same keys in a TOML or JSON
file. Every field is a per-axis triple (x, y, z of the body FRD frame).

Stochastic models (continuous time):
    gyro:   omega_meas = omega_true + b_g + w_g,   w_g white, density ``gyro_noise_density``
            b_g = b_g0 + b_gd,  b_g0 ~ N(0, gyro_bias_turn_on^2) constant,
            b_gd first-order Gauss-Markov, steady-state std ``gyro_bias_drift``,
            correlation time ``gyro_bias_corr_time``.
    accel:  the same with ``accel_*``.
Deterministic per-run errors (1 sigma, default 0): ``*_scale_factor_ppm`` (relative error of
each axis' scale), ``*_misalignment_rad`` (each sensing axis tilted towards the other two
by this much per element: axis i reads ``x_i + m_ij x_j``). The filter does not estimate
them; :mod:`ins.errorstate` adds their effect as consider noise driven by the measured
rate and specific force.

Quantisation (default 0: none): ``*_quantisation_*`` is the output step of one A/D count.
Its noise ``q^2/12`` is in the sample sigma when the input noise dithers the converter. When
it does not (the input noise is well below one count, as for the paper's accelerometers on
a 12-bit board), the mean output of a standing IMU is off by a constant up to half a
count (one code is held where the rest value sits mid-code; near a code edge the noise
still toggles it, and the offset is smaller): the bias that a standstill estimates includes
it, and the offset changes whenever the car starts or stops
(:meth:`ImuErrorModel.rest_offset_sigmas`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import MISSING, asdict, dataclass, fields
from typing import Any

import numpy as np

Triple = tuple[float, float, float]


@dataclass(frozen=True)
class ImuErrorModel:
    """Per-axis IMU error statistics (1 sigma), SI units; see the module docstring."""

    gyro_noise_density_rad_s_rthz: Triple
    gyro_bias_turn_on_rad_s: Triple
    gyro_bias_drift_rad_s: Triple
    gyro_bias_corr_time_s: Triple
    accel_noise_density_m_s2_rthz: Triple
    accel_bias_turn_on_m_s2: Triple
    accel_bias_drift_m_s2: Triple
    accel_bias_corr_time_s: Triple
    gyro_scale_factor_ppm: Triple = (0.0, 0.0, 0.0)
    accel_scale_factor_ppm: Triple = (0.0, 0.0, 0.0)
    gyro_misalignment_rad: Triple = (0.0, 0.0, 0.0)
    accel_misalignment_rad: Triple = (0.0, 0.0, 0.0)
    #: std of the white noise in one output sample (0: unknown, taken as N sqrt(rate));
    #: below N sqrt(rate) when an anti-alias low-pass correlates neighbouring samples.
    gyro_sample_sigma_rad_s: Triple = (0.0, 0.0, 0.0)
    accel_sample_sigma_m_s2: Triple = (0.0, 0.0, 0.0)
    #: output step of one A/D count (0: not quantised); see the module docstring.
    gyro_quantisation_rad_s: Triple = (0.0, 0.0, 0.0)
    accel_quantisation_m_s2: Triple = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (tuple, list)) and len(v) == 3):
                raise ValueError(f"error_model.{f.name} = {v!r}: expected 3 numbers (x, y, z)")
            vals = tuple(float(x) for x in v)
            if not all(math.isfinite(x) for x in vals):
                raise ValueError(f"error_model.{f.name} = {v!r}: expected finite numbers")
            if f.name.endswith("corr_time_s"):
                if any(x <= 0 for x in vals):
                    raise ValueError(f"error_model.{f.name} = {v!r}: expected numbers > 0")
            elif any(x < 0 for x in vals):
                raise ValueError(f"error_model.{f.name} = {v!r}: expected numbers >= 0")
            object.__setattr__(self, f.name, vals)

    def sample_sigmas(self, dt: float) -> tuple[Triple, Triple]:
        """Std of the white noise in one gyro (rad/s) and one accelerometer (m/s^2) sample.

        The model's ``*_sample_sigma_*`` where given, else the density over ``sqrt(dt)``.
        """
        r = math.sqrt(dt)

        def pick(sample: Triple, density: Triple) -> Triple:
            return tuple(s if s > 0 else n / r for s, n in zip(sample, density, strict=True))  # type: ignore[return-value]

        return (
            pick(self.gyro_sample_sigma_rad_s, self.gyro_noise_density_rad_s_rthz),
            pick(self.accel_sample_sigma_m_s2, self.accel_noise_density_m_s2_rthz),
        )

    def rest_offset_sigmas(self, dt: float) -> tuple[Triple, Triple]:
        """Std of the offset a quantiser holds at rest, gyro (rad/s) and accelerometer (m/s^2).

        A quantiser of step ``q`` fed a constant plus Gaussian noise ``s`` (its input noise:
        the sample sigma less ``q^2/12``) has a mean output error that is periodic in the
        constant, the sawtooth of the rounding smoothed by the noise. Over a uniformly
        distributed constant its variance is ``sum_k q^2 exp(-4 pi^2 k^2 s^2/q^2) /
        (2 pi^2 k^2)``: ``q^2/12`` undithered (``s = 0``), and next to nothing once ``s``
        nears one count (0.0015 ``q^2/12`` at ``s = 0.5 q``). The paper's accelerometers
        (``s`` = 0.15 counts): 0.25 ``q^2/12``; its gyros (0.94 counts): none.
        """
        kmax = 2000
        k = np.arange(1, kmax + 1, dtype=float)

        def sigma(q_: Triple, sample: Triple) -> Triple:
            out = []
            for q, ss in zip(q_, sample, strict=True):
                if q <= 0.0:
                    out.append(0.0)
                    continue
                a = 4.0 * np.pi**2 * max(ss * ss - q * q / 12.0, 0.0) / q**2
                terms = np.exp(-a * k**2) / (2.0 * np.pi**2 * k**2)
                # beyond kmax: sum 1/k^2 ~ 1/(kmax + 1/2), weighted by the last exponential
                tail = math.exp(-a * kmax**2) / (2.0 * np.pi**2 * (kmax + 0.5))
                out.append(float(q * math.sqrt(terms.sum() + tail)))
            return tuple(out)  # type: ignore[return-value]

        g, a = self.sample_sigmas(dt)
        return sigma(self.gyro_quantisation_rad_s, g), sigma(self.accel_quantisation_m_s2, a)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ImuErrorModel:
        """Build from a mapping; unknown or missing keys are errors that name the key."""
        names = {f.name for f in fields(cls)}
        for k in data:
            if k not in names:
                raise ValueError(
                    f"error_model.{k}: unknown key; expected one of {', '.join(sorted(names))}"
                )
        required = [f.name for f in fields(cls) if f.default is MISSING]
        missing = [k for k in required if k not in data]
        if missing:
            raise ValueError(
                f"error_model: missing {', '.join(missing)} (3 numbers each, x, y, z)"
            )
        return cls(**{k: tuple(v) if isinstance(v, (list, tuple)) else v for k, v in data.items()})

    def to_dict(self) -> dict[str, list[float]]:
        """Plain-data form, for JSON."""
        return {k: list(v) for k, v in asdict(self).items()}

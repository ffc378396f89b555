"""IMU logs and trajectory CSVs: read, validate, write.

IMU log formats
---------------
``imu.csv`` + ``imu.json`` (as the bench writes them)
    columns ``t, gyro_x, gyro_y, gyro_z, accel_x, accel_y, accel_z`` in s, rad/s, m/s^2,
    body FRD; ``imu.json`` beside it declares ``sample_kind`` (``interval_mean`` or
    ``point``), ``rate_hz``, ``frame``, ``units``, ``profile``, ``site`` (``lat_deg``,
    ``lon_deg``, ``alt_m``) and ``error_model`` (:class:`ins.imu_model.ImuErrorModel`).
    A ``units`` entry ``{"t": "ms", "gyro": "deg/s", "accel": "g"}`` is honoured.
NPZ
    arrays ``t`` (n,), ``gyro`` (n, 3), ``accel`` (n, 3) in SI and ``meta``, a 0-d string
    holding the same JSON as imu.json (:func:`write_imu_npz`).
any CSV
    with a header row and a :class:`ColumnMap` saying which column is which, their units
    and axis sign flips (:func:`read_csv_log`).

Every log is validated: columns present, values finite, time strictly increasing
(duplicate stamps and time going backwards are distinct errors), uniform sampling at the
stated or inferred rate. Problems raise :class:`LogError` (a ``ValueError``) with a
one-line message naming the file, column and line.

Dropped samples: an interval of ``m`` sampling intervals (``m >= 2``, within the rate's
tolerance) is ``m - 1`` samples the logger lost. By default such a log is refused, as any
other irregular interval is. Read with ``max_gap_s`` > 0, gaps of up to that many seconds
of lost samples are bridged (:func:`bridge_gaps`): the lost stamps are put back, their
values interpolated linearly between the samples either side, and ``ImuLog.filled`` marks
them. The navigation coasts over them on the interpolated motion; its standstill detector
and rest noise use each window's real samples only (noise-free interpolated samples would
look like a car at rest).

Trajectory CSV (truth.csv, nav.csv): columns ``t_s, lat_deg, lon_deg, alt_m, v_n_m_s,
v_e_m_s, v_d_m_s, roll_deg, pitch_deg, yaw_deg, north_m, east_m, down_m`` (NED from an
origin; :data:`TRAJECTORY_COLUMNS`). nav.csv's first line is :data:`NAV_CSV_MARK`, so that
a navigation solution is not taken for a truth. Files with the columns' earlier names
(``t, lat, lon, ...``, :data:`LEGACY_TRAJECTORY_COLUMNS`) are read too.
"""

from __future__ import annotations

import csv
import io
import json
import numbers
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ins import earth
from ins.atomic import atomic_write
from ins.imu_model import ImuErrorModel

Array = NDArray[np.float64]

IMU_COLUMNS = ("t", "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")
TRAJECTORY_COLUMNS = (
    "t_s",
    "lat_deg",
    "lon_deg",
    "alt_m",
    "v_n_m_s",
    "v_e_m_s",
    "v_d_m_s",
    "roll_deg",
    "pitch_deg",
    "yaw_deg",
    "north_m",
    "east_m",
    "down_m",
)
#: the same columns as files written before the names carried their units: read, never written
LEGACY_TRAJECTORY_COLUMNS = (
    "t", "lat", "lon", "alt", "v_n", "v_e", "v_d", "roll", "pitch", "yaw", "north", "east", "down"
)  # fmt: skip
#: nav.csv's first line, which tells a navigation solution from a truth (truth.csv has none)
NAV_CSV_MARK = "# insbench nav.csv: a navigation solution, not a truth"
TRAJECTORY_UNITS = ("s", "deg", "deg", "m", "m/s", "m/s", "m/s", "deg", "deg", "deg", "m", "m", "m")
#: Number formats of the trajectory columns (lat/lon to 1e-10 deg, metres to 1e-5 m).
TRAJECTORY_FORMATS = ["%.6f", "%.10f", "%.10f"] + ["%.5f"] * 4 + ["%.6f"] * 3 + ["%.5f"] * 3

#: Unit name -> factor to SI.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
GYRO_UNITS = {"rad/s": 1.0, "deg/s": earth.DEG_TO_RAD, "deg/h": earth.DPH_TO_RPS}
ACCEL_UNITS = {"m/s^2": 1.0, "m/s2": 1.0, "g": earth.G0}
KINDS = ("interval_mean", "point")
#: relative tolerance of each sampling interval about 1 / rate_hz (or a whole number of them)
RATE_TOL = 0.05


class LogError(ValueError):
    """A malformed log or trajectory file; the message is one line."""


def _unit(kind: str, name: str, table: dict[str, float]) -> float:
    if name not in table:
        raise LogError(f"{kind} unit {name!r}: unknown; expected one of {', '.join(table)}")
    return table[name]


@dataclass(frozen=True)
class ColumnMap:
    """Which CSV column is which, and in what units.

    ``gyro``/``accel`` name the columns of the body FRD x, y, z axes (choose them to permute
    axes); ``gyro_sign``/``accel_sign`` flip axes (e.g. ``(1, -1, -1)`` for a FLU sensor).
    Units: ``time_unit`` s|ms|us, ``gyro_unit`` rad/s|deg/s|deg/h, ``accel_unit`` m/s^2|g.
    """

    t: str = "t"
    gyro: tuple[str, str, str] = ("gyro_x", "gyro_y", "gyro_z")
    accel: tuple[str, str, str] = ("accel_x", "accel_y", "accel_z")
    time_unit: str = "s"
    gyro_unit: str = "rad/s"
    accel_unit: str = "m/s^2"
    gyro_sign: tuple[float, float, float] = (1.0, 1.0, 1.0)
    accel_sign: tuple[float, float, float] = (1.0, 1.0, 1.0)
    delimiter: str = ","

    def __post_init__(self) -> None:
        _unit("time", self.time_unit, TIME_UNITS)
        _unit("gyro", self.gyro_unit, GYRO_UNITS)
        _unit("accel", self.accel_unit, ACCEL_UNITS)
        for name in ("gyro", "accel", "gyro_sign", "accel_sign"):
            if len(getattr(self, name)) != 3:
                raise LogError(
                    f"column map: {name} = {getattr(self, name)!r}: expected 3 entries (x, y, z)"
                )
        for name in ("gyro_sign", "accel_sign"):
            if any(s not in (1, -1) for s in getattr(self, name)):
                raise LogError(
                    f"column map: {name} = {getattr(self, name)!r}: expected +1 or -1 per axis"
                )


@dataclass(frozen=True)
class ImuLog:
    """A validated IMU log in SI, body FRD.

    ``t`` (n,) s, ``gyro`` (n, 3) rad/s ``omega_ib_b``, ``accel`` (n, 3) m/s^2 ``f_b``;
    ``kind`` is the sample kind, ``rate_hz`` the sampling rate; the site (``lat``, ``lon``
    rad, ``alt`` m), ``profile`` and ``error_model`` are None when the log does not say.
    ``filled`` (n,) bool marks the samples put back in place of dropped ones (None: none;
    :func:`bridge_gaps`).
    """

    t: Array
    gyro: Array
    accel: Array
    kind: str
    rate_hz: float
    lat: float | None = None
    lon: float | None = None
    alt: float | None = None
    profile: str | None = None
    error_model: ImuErrorModel | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    filled: NDArray[np.bool_] | None = None

    @property
    def dt(self) -> float:
        """Nominal sampling interval, s."""
        return 1.0 / self.rate_hz

    def __len__(self) -> int:
        return len(self.t)

    def window(self, t_start: float, t_end: float) -> ImuLog:
        """Return the samples with ``t_start <= t <= t_end``."""
        m = (self.t >= t_start) & (self.t <= t_end)
        filled = None if self.filled is None else self.filled[m]
        return replace(self, t=self.t[m], gyro=self.gyro[m], accel=self.accel[m], filled=filled)


def validate_time(
    t: Array,
    source: str,
    rate_hz: float | None = None,
    tol: float = RATE_TOL,
    lines: Array | None = None,
    uniform: bool = True,
    max_gap_s: float = 0.0,
) -> float:
    """Check stamps ``t`` (n,) s and return the sampling rate (Hz), stated or inferred.

    Stamps must be finite and strictly increasing; with ``uniform`` every interval must be
    within ``tol`` (relative) of ``1 / rate_hz`` (or of the median interval), or, with
    ``max_gap_s`` > 0, within ``tol`` of a whole number ``m`` of them whose ``m - 1`` lost
    samples span at most ``max_gap_s`` (:func:`bridge_gaps` puts them back). ``lines``
    (n,) are the file lines of the samples, for the messages (default: sample indices).
    """

    def at(i: int) -> str:
        return f"line {lines[i]}" if lines is not None else f"sample {i}"

    if len(t) < 2:
        raise LogError(f"{source}: {len(t)} samples: expected at least 2")
    bad = np.flatnonzero(~np.isfinite(t))
    if len(bad):
        raise LogError(f"{source}: column t is not finite ({t[bad[0]]}) at {at(bad[0])}")
    d = np.diff(t)
    k = np.flatnonzero(d == 0)
    if len(k):
        i = int(k[0]) + 1
        raise LogError(
            f"{source}: duplicate time stamp t = {t[i]:.9g} s at {at(i - 1)} and {at(i)}"
        )
    k = np.flatnonzero(d < 0)
    if len(k):
        i = int(k[0]) + 1
        raise LogError(
            f"{source}: time goes backwards at {at(i)}: t = {t[i]:.9g} s after {t[i - 1]:.9g} s"
        )
    ok = isinstance(rate_hz, numbers.Real) and not isinstance(rate_hz, bool)
    if rate_hz is not None and not (ok and np.isfinite(rate_hz) and rate_hz > 0):
        raise LogError(f"{source}: rate_hz = {rate_hz!r}: expected a number > 0")
    if not (np.isfinite(max_gap_s) and max_gap_s >= 0):
        raise LogError(f"{source}: max_gap_s = {max_gap_s!r}: expected a number >= 0 (s)")
    if not (0 < tol < 0.5):  # at 0.5 an interval could be m or m + 1 of them
        raise LogError(f"{source}: rate_tol = {tol!r}: expected a fraction in (0, 0.5)")
    typical = float(np.median(d))
    dt = 1.0 / rate_hz if rate_hz is not None else typical
    if uniform and rate_hz is not None and abs(typical - dt) > tol * dt:
        # Most intervals off the stated rate: the rate is wrong (or the stamps' unit), not
        # the log; the interval-by-interval message would call it a gap or samples dropped.
        raise LogError(
            f"{source}: rate_hz = {rate_hz:g}: expected the log's rate, {1.0 / typical:.6g} Hz "
            f"from its median interval {typical:.6g} s (or the stamps in another unit)"
        )
    m, whole = _whole_intervals(d, dt, tol)
    k = np.flatnonzero(~whole | ((m > 1) & ((m - 1) * dt > max_gap_s * (1 + 1e-9))))
    if uniform and len(k):
        i = int(k[0]) + 1
        lost = int(m[i - 1]) - 1
        dropped = f"{lost} sample{'s' if lost > 1 else ''} dropped"
        if whole[i - 1] and max_gap_s > 0:
            raise LogError(
                f"{source}: {dropped} before {at(i)} ({lost * dt:.6g} s): longer"
                f" than max_gap_s = {max_gap_s:g} s"
            )
        what = (
            f"1/rate_hz = {dt:.6g} s" if rate_hz is not None else f"the median interval {dt:.6g} s"
        )
        hint = (
            f": {dropped} (max_gap_s, --max-gap-s, bridges such gaps)"
            if whole[i - 1]
            else " (gap, jitter or wrong rate; rate_tol, --rate-tol, widens the tolerance)"
        )
        raise LogError(
            f"{source}: sampling interval {d[i - 1]:.6g} s before {at(i)} differs"
            f" from {what} by more than {tol:.0%}{hint}"
        )
    return float(rate_hz) if rate_hz is not None else 1.0 / dt


def _whole_intervals(
    d: Array, dt: float, tol: float
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Return each interval ``d`` as ``m`` intervals ``dt`` (>= 1), and if it is whole.

    Whole within ``tol`` (relative to ``dt``): ``m - 1`` samples were lost before it.
    """
    m = np.maximum(np.rint(d / dt), 1).astype(np.int64)
    return m, np.abs(d - m * dt) <= tol * dt


def bridge_gaps(
    t: ArrayLike, values: ArrayLike, rate_hz: float, tol: float = RATE_TOL
) -> tuple[Array, Array, NDArray[np.bool_]]:
    """Put back the samples a logger dropped: ``(t, values, filled)``.

    ``t`` (n,) s, checked by :func:`validate_time` (every interval a whole number ``m`` of
    ``1 / rate_hz``, within ``tol``); ``values`` (n, k). Each interval of ``m >= 2`` gets
    ``m - 1`` stamps spread evenly over it, and values interpolated linearly between the
    samples either side; ``filled`` (N,) marks them. A log without gaps comes back as it
    is (copies), with ``filled`` all False.

    Linear interpolation is the motion's chord over the gap: for a car (below 2 Hz) over a
    few samples it is close, but it has none of the sensor noise the filter models, which
    is why the standstill detector tests each window on its real samples only
    (:func:`ins.aids.build_schedule`).
    """
    t = np.asarray(t, dtype=float)
    v = np.asarray(values, dtype=float)
    if v.ndim != 2 or v.shape[0] != t.size:
        raise ValueError(f"bridge_gaps: values of shape {v.shape}: expected ({t.size}, k)")
    dt = 1.0 / rate_hz
    d = np.diff(t)
    m = np.ones(t.size, dtype=np.int64)  # samples each real one stands for, itself included
    if t.size > 1:
        m[1:], whole = _whole_intervals(d, dt, tol)
        if not whole.all():
            raise ValueError("bridge_gaps: an interval is not a whole number of 1/rate_hz")
    pos = np.cumsum(m) - 1  # index of each real sample on the full grid
    N = int(pos[-1]) + 1 if t.size else 0
    filled = np.ones(N, dtype=bool)
    filled[pos] = False
    grid = np.arange(N, dtype=float)
    t_out = np.interp(grid, pos, t)
    v_out = np.empty((N, v.shape[1]))
    for c in range(v.shape[1]):
        v_out[:, c] = np.interp(grid, pos, v[:, c])
    v_out[pos] = v  # the real samples exactly
    t_out[pos] = t
    return t_out, v_out, filled


def gap_summary(t: ArrayLike, filled: ArrayLike | None) -> dict[str, Any]:
    """Count what :func:`bridge_gaps` put back: ``samples``, ``gaps``, the ``longest_s`` (s).

    The longest gap is the time between the real samples either side less one interval.
    """
    t = np.asarray(t, dtype=float)
    f = np.zeros(t.size, bool) if filled is None else np.asarray(filled, bool)
    if not f.any():
        return {"samples": 0, "gaps": 0, "longest_s": 0.0}
    e = np.diff(np.r_[0, f.astype(np.int8), 0])
    a, b = np.flatnonzero(e == 1), np.flatnonzero(e == -1)  # runs [a, b) of filled samples
    span = t[np.minimum(b, t.size - 1)] - t[np.maximum(a - 1, 0)]
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    return {"samples": int(f.sum()), "gaps": int(a.size), "longest_s": float(span.max() - dt)}


def read_text(path: str | Path) -> str:
    """Return a log file's text: UTF-8, with or without a byte-order mark (as Windows writes).

    A file that cannot be read, or is not UTF-8 text, is a :class:`LogError` naming it (and
    the line of the first byte that does not decode).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise LogError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise LogError(
            f"{path}: byte 0x{data[exc.start]:02x} at line {line} is not UTF-8: expected a "
            "text file in UTF-8 (or ASCII)"
        ) from None


def read_table(
    path: str | Path,
    names: Sequence[str],
    delimiter: str = ",",
    alias: Sequence[str] = (),
    allow_empty: bool = False,
) -> tuple[dict[str, Array], Array, list[str]]:
    """Columns ``names`` of a headed CSV as float arrays, each row's file line, the notes.

    The notes are the ``#`` lines before the header, stripped. ``alias``: the same columns
    under other names, read (under ``names``' keys) where the header lacks one of ``names``
    and has them all. Blank lines and ``#`` lines before the header are skipped, and blank
    lines after it; errors name the file's column and line (the first line is line 1). A
    file without data rows is refused unless ``allow_empty``. The IMU and trajectory CSVs,
    and the aids' logs (``ins.aids``), are read by it.
    """
    path = Path(path)
    rows = list(csv.reader(io.StringIO(read_text(path), newline=""), delimiter=delimiter))
    first = 0  # leading comment lines ("# ...", as nav.csv's mark) and blank lines
    while first < len(rows) and (
        not any(c.strip() for c in rows[first]) or rows[first][0].lstrip().startswith("#")
    ):
        first += 1
    if first == len(rows):
        raise LogError(f"{path}: empty file, expected a header row")
    notes = [delimiter.join(r).strip() for r in rows[:first] if any(c.strip() for c in r)]
    header = [h.strip() for h in rows[first]]
    missing = [n for n in names if n not in header]
    cols = names
    if missing:
        if not alias or not all(a in header for a in alias):
            raise LogError(f"{path}: missing column {missing[0]!r} (columns: {', '.join(header)})")
        cols = list(alias)
    body_rows = enumerate(rows[first + 1 :])
    numbered = [(first + i + 2, r) for i, r in body_rows if r and any(c.strip() for c in r)]
    if not numbered and not allow_empty:
        raise LogError(f"{path}: no data rows")
    lines = np.array([ln for ln, _ in numbered])
    body = [r for _, r in numbered]
    for ln, r in numbered:
        if len(r) != len(header):
            raise LogError(f"{path}: line {ln} has {len(r)} fields, the header {len(header)}")
    out = {}
    for key, n in zip(names, cols, strict=True):
        j = header.index(n)
        try:
            col = np.array([r[j] for r in body], dtype=float)
        except ValueError:
            for ln, r in numbered:
                try:
                    float(r[j])
                except ValueError:
                    raise LogError(
                        f"{path}: column {n} has {r[j]!r} at line {ln}: expected a number"
                    ) from None
            raise
        bad = np.flatnonzero(~np.isfinite(col))
        if len(bad):
            raise LogError(
                f"{path}: column {n} is not finite ({col[bad[0]]}) at line {lines[bad[0]]}"
            )
        out[key] = col
    return out, lines, notes


def read_csv_log(
    path: str | Path,
    columns: ColumnMap = ColumnMap(),
    *,
    kind: str,
    rate_hz: float | None = None,
    rate_tol: float = RATE_TOL,
    site_lla: ArrayLike | None = None,
    error_model: ImuErrorModel | None = None,
    profile: str | None = None,
    max_gap_s: float = 0.0,
) -> ImuLog:
    """Read and validate any headed IMU CSV mapped by ``columns``; returns SI, body FRD.

    ``kind`` ``interval_mean`` or ``point``; ``rate_hz`` stated (checked) or inferred from
    the median interval; ``site_lla`` (lat rad, lon rad, alt m) optional; ``max_gap_s``
    (s) the longest run of dropped samples to bridge (0: a gap is refused; module
    docstring). ``rate_tol`` is each interval's relative tolerance about ``1 / rate_hz``
    (below 0.5): wider for a logger whose stamps jitter while the IMU samples evenly. The
    navigation integrates over the nominal interval, not the stamps' own.
    """
    path = Path(path)
    if kind not in KINDS:
        raise LogError(f"{path}: sample kind {kind!r}: expected one of {', '.join(KINDS)}")
    names = [columns.t, *columns.gyro, *columns.accel]
    tab, lines, _ = read_table(path, names, columns.delimiter)
    t = tab[columns.t] * TIME_UNITS[columns.time_unit]
    rate = validate_time(t, str(path), rate_hz, rate_tol, lines, max_gap_s=max_gap_s)
    gs = GYRO_UNITS[columns.gyro_unit] * np.asarray(columns.gyro_sign, dtype=float)
    acs = ACCEL_UNITS[columns.accel_unit] * np.asarray(columns.accel_sign, dtype=float)
    gyro = np.column_stack([tab[c] for c in columns.gyro]) * gs
    accel = np.column_stack([tab[c] for c in columns.accel]) * acs
    lat = lon = alt = None
    if site_lla is not None:
        lat, lon, alt = (float(v) for v in np.asarray(site_lla, dtype=float).reshape(3))
    log = ImuLog(t, gyro, accel, kind, rate, lat, lon, alt, profile, error_model)
    return _bridged(log, rate_tol) if max_gap_s > 0 else log


def _bridged(log: ImuLog, tol: float) -> ImuLog:
    """``log`` with its dropped samples put back (:func:`bridge_gaps`); unchanged when none were."""
    t, v, filled = bridge_gaps(log.t, np.hstack([log.gyro, log.accel]), log.rate_hz, tol)
    if not filled.any():
        return log
    if log.filled is not None:  # a log bridged before: its marks stay where its samples went
        filled[~filled] = log.filled
    return replace(log, t=t, gyro=v[:, :3], accel=v[:, 3:], filled=filled)


def _from_meta(meta: dict[str, Any], source: str) -> dict[str, Any]:
    """Keyword arguments of :func:`read_csv_log` from imu.json metadata."""
    kind = meta.get("sample_kind")
    if kind is None:
        raise LogError(f"{source}: no 'sample_kind' (expected interval_mean or point)")
    out: dict[str, Any] = {
        "kind": kind,
        "rate_hz": meta.get("rate_hz"),
        "profile": meta.get("profile"),
    }
    site = meta.get("site")
    if site is not None:
        try:
            out["site_lla"] = (
                site["lat_deg"] * earth.DEG_TO_RAD,
                site["lon_deg"] * earth.DEG_TO_RAD,
                site["alt_m"],
            )
        except (KeyError, TypeError):
            raise LogError(f"{source}: site {site!r}: expected lat_deg, lon_deg, alt_m") from None
    if meta.get("error_model") is not None:
        try:
            out["error_model"] = ImuErrorModel.from_dict(meta["error_model"])
        except (ValueError, TypeError) as exc:
            raise LogError(f"{source}: {exc}") from None
    return out


def _units_map(meta: dict[str, Any]) -> ColumnMap:
    units = meta.get("units") or {}
    return ColumnMap(
        time_unit=units.get("t", "s"),
        gyro_unit=units.get("gyro", "rad/s"),
        accel_unit=units.get("accel", "m/s^2"),
    )


def _load_json(path: Path) -> dict[str, Any]:
    try:
        meta = json.loads(read_text(path))
    except json.JSONDecodeError as exc:
        raise LogError(f"{path}: invalid JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(meta, dict):
        raise LogError(f"{path}: expected a JSON object")
    return meta


def read_imu_csv(path: str | Path, max_gap_s: float = 0.0, rate_tol: float = RATE_TOL) -> ImuLog:
    """Read a bench log: ``imu.csv`` (or its directory) with ``imu.json`` beside it.

    ``max_gap_s``: the longest run of dropped samples to bridge, s; ``rate_tol``: each
    interval's relative tolerance (:func:`read_csv_log`).
    """
    path = Path(path)
    if path.is_dir():
        path = path / "imu.csv"
    if not path.is_file():
        raise LogError(f"{path}: no such file; expected a bench log (imu.csv, or its folder)")
    jpath = path.with_name("imu.json")
    if not jpath.is_file():
        raise LogError(
            f"{path}: no imu.json beside it, so its units and sample kind are unknown: expected "
            "a bench log (imu.csv with its imu.json), or a foreign CSV read with them given "
            "(read_csv_log(kind=...); insbench nav --log-spec FILE.toml)"
        )
    meta = _load_json(jpath)
    log = read_csv_log(
        path,
        _units_map(meta),
        **_from_meta(meta, str(jpath)),
        max_gap_s=max_gap_s,
        rate_tol=rate_tol,
    )
    return replace(log, meta=meta)


def read_imu_npz(path: str | Path, max_gap_s: float = 0.0, rate_tol: float = RATE_TOL) -> ImuLog:
    """Read an NPZ log (arrays ``t``, ``gyro``, ``accel`` and the JSON string ``meta``).

    ``max_gap_s``: the longest run of dropped samples to bridge, s; ``rate_tol``: each
    interval's relative tolerance (:func:`read_csv_log`).
    """
    path = Path(path)
    if path.is_file() and not zipfile.is_zipfile(path):  # numpy would try it as a pickle
        raise LogError(f"{path}: not an NPZ archive (the zip of arrays that write_imu_npz writes)")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise LogError(f"{path}: cannot read as NPZ ({exc})") from None
    for k in ("t", "gyro", "accel", "meta"):
        if k not in data:
            raise LogError(f"{path}: missing array {k!r} (arrays: {', '.join(data)})")
    try:
        meta = json.loads(str(data["meta"]))
    except json.JSONDecodeError as exc:
        raise LogError(f"{path}: array 'meta' is not JSON ({exc.msg})") from None
    t = np.asarray(data["t"], dtype=float).reshape(-1)
    kw = _from_meta(meta, f"{path}:meta")
    for k in ("gyro", "accel"):
        a = np.asarray(data[k], dtype=float)
        if a.shape != (len(t), 3):
            raise LogError(f"{path}: array {k!r} has shape {a.shape}: expected ({len(t)}, 3)")
        bad = np.argwhere(~np.isfinite(a))
        if len(bad):
            i, j = bad[0]
            raise LogError(f"{path}: {k}_{'xyz'[j]} is not finite ({a[i, j]}) at sample {i}")
        data[k] = a
    if kw["kind"] not in KINDS:
        raise LogError(f"{path}: sample kind {kw['kind']!r}: expected one of {', '.join(KINDS)}")
    filled = None
    if "filled" in data:  # a bridged log's mark (write_imu_npz)
        filled = np.asarray(data["filled"])
        if filled.dtype != bool or filled.shape != t.shape:
            raise LogError(
                f"{path}: array 'filled' has dtype {filled.dtype} and shape {filled.shape}:"
                f" expected bool ({len(t)},)"
            )
    rate = validate_time(t, str(path), kw["rate_hz"], rate_tol, max_gap_s=max_gap_s)
    lat, lon, alt = kw.get("site_lla", (None, None, None))
    log = ImuLog(
        t,
        data["gyro"],
        data["accel"],
        kw["kind"],
        rate,
        lat,
        lon,
        alt,
        kw["profile"],
        kw.get("error_model"),
        meta,
        filled if filled is not None and filled.any() else None,
    )
    return _bridged(log, rate_tol) if max_gap_s > 0 else log


def read_imu_log(path: str | Path, max_gap_s: float = 0.0, rate_tol: float = RATE_TOL) -> ImuLog:
    """Read a bench log by its path: ``.npz``, or ``imu.csv`` / its directory.

    ``max_gap_s``: the longest run of dropped samples to bridge, s; ``rate_tol``: each
    interval's relative tolerance (:func:`read_csv_log`).
    """
    read = read_imu_npz if Path(path).suffix == ".npz" else read_imu_csv
    return read(path, max_gap_s, rate_tol)


def log_meta(log: ImuLog) -> dict[str, Any]:
    """imu.json metadata describing ``log`` (SI units, body FRD)."""
    meta = dict(log.meta)
    meta.update(
        {
            "sample_kind": log.kind,
            "rate_hz": log.rate_hz,
            "frame": "body FRD",
            "columns": list(IMU_COLUMNS),
            "units": {"t": "s", "gyro": "rad/s", "accel": "m/s^2"},
            "profile": log.profile,
        }
    )
    if log.lat is not None and log.lon is not None:
        meta["site"] = {
            "lat_deg": log.lat * earth.RAD_TO_DEG,
            "lon_deg": log.lon * earth.RAD_TO_DEG,
            "alt_m": log.alt,
        }
    if log.error_model is not None:
        meta["error_model"] = log.error_model.to_dict()
    return meta


def write_imu_npz(path: str | Path, log: ImuLog) -> Path:
    """Write ``log`` as an NPZ log atomically.

    A bridged log (``ImuLog.filled``) keeps its mark as the bool array ``filled``, so that
    its put-back samples are not read back as measurements.
    """
    arrays: dict[str, Any] = {"t": log.t, "gyro": log.gyro, "accel": log.accel}
    if log.filled is not None and log.filled.any():
        arrays["filled"] = np.asarray(log.filled, bool)

    def write(fh: Any) -> None:
        np.savez(fh, **arrays, meta=np.array(json.dumps(log_meta(log))))

    return atomic_write(path, write, mode="wb")


# --- trajectories ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Trajectory:
    """A trajectory read from truth.csv / nav.csv, in SI.

    ``t`` (n,) s, ``lat``/``lon`` (n,) rad, ``alt`` (n,) m, ``v_n`` (n, 3) m/s, ``rpy``
    (n, 3) rad, ``ned`` (n, 3) m from the file's origin.
    """

    t: Array
    lat: Array
    lon: Array
    alt: Array
    v_n: Array
    rpy: Array
    ned: Array

    def __len__(self) -> int:
        return len(self.t)


def write_nav_csv(path: str | Path, nav: Any, origin_lla: ArrayLike) -> Path:
    """Write a navigation solution as nav.csv atomically (the truth.csv columns and formats).

    Its first line is :data:`NAV_CSV_MARK`, then the header. ``nav`` has ``t``, ``lat``,
    ``lon``, ``alt``, ``v_n`` and ``rpy`` (e.g. :class:`ins.strapdown.NavSolution`);
    ``origin_lla`` (lat rad, lon rad, alt m) is the origin of the north/east/down columns.
    """
    lat0, lon0, alt0 = (float(v) for v in np.asarray(origin_lla, dtype=float).reshape(3))
    lla = np.column_stack([nav.lat, nav.lon, nav.alt])
    ned = earth.ned_from_lla(lat0, lon0, alt0, lla)
    r2d = earth.RAD_TO_DEG
    table = np.column_stack(
        [nav.t, lla[:, 0] * r2d, lla[:, 1] * r2d, lla[:, 2], nav.v_n, nav.rpy * r2d, ned]
    )

    def write(fh: Any) -> None:
        np.savetxt(
            fh,
            table,
            fmt=TRAJECTORY_FORMATS,
            delimiter=",",
            header=NAV_CSV_MARK + "\n" + ",".join(TRAJECTORY_COLUMNS),
            comments="",
        )

    return atomic_write(path, write)


def read_trajectory_csv(path: str | Path, *, truth: bool = False) -> Trajectory:
    """Read truth.csv or nav.csv (degrees at the edge, radians inside); validated.

    With ``truth``, the file is to be scored against, and a navigation solution (a nav.csv,
    whose first line is :data:`NAV_CSV_MARK`) is refused: scored against itself, a run
    would read 0 m.
    """
    path = Path(path)
    tab, lines, notes = read_table(
        path, list(TRAJECTORY_COLUMNS), ",", alias=LEGACY_TRAJECTORY_COLUMNS
    )
    if truth and notes[:1] == [NAV_CSV_MARK]:
        raise LogError(
            f"{path}: a navigation solution (nav.csv), not a truth; expected a truth.csv"
        )
    t = tab["t_s"]
    validate_time(t, str(path), lines=lines, uniform=False)
    d2r = earth.DEG_TO_RAD
    return Trajectory(
        t=t,
        lat=tab["lat_deg"] * d2r,
        lon=tab["lon_deg"] * d2r,
        alt=tab["alt_m"],
        v_n=np.column_stack([tab["v_n_m_s"], tab["v_e_m_s"], tab["v_d_m_s"]]),
        rpy=np.column_stack([tab["roll_deg"], tab["pitch_deg"], tab["yaw_deg"]]) * d2r,
        ned=np.column_stack([tab["north_m"], tab["east_m"], tab["down_m"]]),
    )

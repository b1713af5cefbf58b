"""NanoBench flight logs into time-aligned SI arrays, with the rows that are not real found and cut.

A NanoBench CSV (docs/validation.md, the shipped ``data/nanobench/README.md``) has one row per
10 ms and 52 columns from streams logged at different rates and aligned by holding the last
value. :func:`read_flight` reads one file (``.csv``, ``.csv.xz`` or ``.csv.gz``) and its
``<stem>_metadata.yaml`` when present; :func:`read_directory` reads every flight below a folder
and records the files it refuses instead of stopping.

A malformed file (a missing column, no rows, a value that is not a number, time that does not
increase) raises :class:`~fxtquad.errors.InputError` with one line. Rows that are not real
are cut, each run of them recorded in :attr:`RealFlight.cuts` as ``(start_row, end_row,
reason)`` (end exclusive, in the file's row numbers):

* a stream that stopped and was carried on by extrapolation: its values run in an exact
  straight line (second difference zero, against time or against the row number) with a
  non-zero slope from some row to the end of the file (PWM, setpoints, estimate, IMU, PID
  outputs, motion capture, battery), or the battery held at one value for
  :data:`HELD_BATTERY` seconds to the end while the motors run;
* PWM outside ``0..65535`` (:data:`PWM_MAX`);
* a battery voltage below :data:`BATTERY_FLOOR` (the firmware cuts its motors there);
* a non-finite value.

A stopped stream makes every row from its first extrapolated row on unreal (the streams are
one vehicle: a flight whose PWM is invented cannot be scored on its position either).
"""

from __future__ import annotations

import gzip
import hashlib
import io
import lzma
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError

#: Gravity the accelerometer's unit refers to [m/s^2] (1 g in the logs).
G_LOG = 9.81
#: Largest PWM ratio [counts] the firmware writes (16 bit).
PWM_MAX = 65535.0
#: Battery voltage below which the firmware stops its motors [V] (facts sheet 4.3).
BATTERY_FLOOR = 2.0
#: Shortest exact straight-line tail [rows] read as an extrapolated stream (0.1 s at 100 Hz).
MIN_RUN = 10
#: Battery held at one value this long [s] to the end of the file, motors running: a stopped stream.
HELD_BATTERY = 2.0
#: Height above the ground level of the first rows [m] at which the vehicle counts as airborne.
AIRBORNE = 0.05
#: Largest file read, after decompression [bytes] (a 42 s flight is ~2.8 MB).
MAX_FILE_BYTES = 256 << 20
#: File name endings read as flights.
SUFFIXES = (".csv", ".csv.xz", ".csv.gz")

_M = ("motor_motor_m1", "motor_motor_m2", "motor_motor_m3", "motor_motor_m4")
#: Columns each stream of the log owns (a stream stops as a whole).
STREAMS: dict[str, tuple[str, ...]] = {
    "motion capture": ("px", "py", "pz", "qx", "qy", "qz", "qw", "vx", "vy", "vz"),
    "imu": ("imu_acc_x", "imu_acc_y", "imu_acc_z", "imu_gyro_x", "imu_gyro_y", "imu_gyro_z"),
    "motor": _M,
    "estimator": ("est_stateEstimate_x", "est_stateEstimate_y", "est_stateEstimate_z", "est_stateEstimate_vx",
                  "est_stateEstimate_vy", "est_stateEstimate_vz", "est_stateEstimate_ax", "est_stateEstimate_ay",
                  "est_stateEstimate_az"),
    "attitude estimate": ("att_stateEstimate_roll", "att_stateEstimate_pitch", "att_stateEstimate_yaw"),
    "setpoint": ("sp_ctrltarget_x", "sp_ctrltarget_y", "sp_ctrltarget_z"),
    "pid output": ("pid_controller_roll", "pid_controller_pitch", "pid_controller_yaw", "pid_controller_cmd_thrust"),
    "battery": ("pwr_pm_vbat",),
}
#: Every column a flight must have.
REQUIRED = ("t", "roll", "pitch", "yaw", "sp_ctrltarget_yaw") + tuple(c for cols in STREAMS.values() for c in cols)


@dataclass(frozen=True)
class RealFlight:
    """One real flight over its kept rows, SI units (angles in rad, accelerations in m/s^2).

    Attributes
    ----------
    file : str
        Name relative to the directory it was read from (or the file name).
    t : (n,) ndarray
        Time from the file's first row [s].
    position, velocity : (n, 3) ndarray
        Motion capture, world frame z up [m], [m/s].
    quaternion : (n, 4) ndarray
        Attitude from motion capture, scalar last ``(qx, qy, qz, qw)``.
    euler : (n, 3) ndarray
        ZYX roll, pitch, yaw from motion capture [rad].
    gyro : (n, 3) ndarray
        Gyroscope, body frame [rad/s].
    specific_force : (n, 3) ndarray
        Accelerometer, body frame [m/s^2] (logged g times :data:`G_LOG`).
    pwm : (n, 4) ndarray
        Motor PWM ratios M1..M4 after battery compensation and cap [counts, 0..65535].
    vbat : (n,) ndarray
        Battery voltage [V].
    estimate_position, estimate_velocity, estimate_acceleration : (n, 3) ndarray
        On-board EKF [m], [m/s], [m/s^2].
    estimate_euler : (n, 3) ndarray
        On-board EKF attitude, standard ZYX signs [rad] (the log's legacy pitch sign undone).
    setpoint_position : (n, 3) ndarray
        Position setpoint the on-board controller tracked [m] (0 before take-off).
    setpoint_yaw_raw : (n,) ndarray
        ``sp_ctrltarget_yaw`` as logged (a yaw-rate setpoint [deg/s] in this firmware).
    pid_outputs : (n, 4) ndarray
        On-board PID roll, pitch, yaw, cmd_thrust as logged (firmware units; stale in Mellinger flights).
    controller_hint : str
        ``"cf-mellinger"`` when the path contains ``mellinger`` or ``_mell``, else ``"cf-pid"``.
    metadata : dict
        The ``_metadata.yaml`` beside the file, or empty.
    rows : (n,) ndarray of int
        The file's row number (0-based, header excluded) of each kept row.
    n_rows : int
        Data rows in the file.
    takeoff_index, landing_index : int or None
        Kept-row indices of the first airborne row and one past the last (``None`` if it never flew).
    cuts : list of (int, int, str)
        Runs of the file's rows that are not real: ``(start_row, end_row, reason)``, end exclusive.
    real_fraction : float
        Share of the file's rows kept [-].
    digest : str
        SHA-256 of the file's (decompressed) bytes: two names of one flight share it.
    """

    file: str
    t: np.ndarray
    position: np.ndarray
    quaternion: np.ndarray
    euler: np.ndarray
    velocity: np.ndarray
    gyro: np.ndarray
    specific_force: np.ndarray
    pwm: np.ndarray
    vbat: np.ndarray
    estimate_position: np.ndarray
    estimate_velocity: np.ndarray
    estimate_acceleration: np.ndarray
    estimate_euler: np.ndarray
    setpoint_position: np.ndarray
    setpoint_yaw_raw: np.ndarray
    pid_outputs: np.ndarray
    controller_hint: str
    metadata: dict = field(default_factory=dict)
    rows: np.ndarray = None
    n_rows: int = 0
    takeoff_index: int | None = None
    landing_index: int | None = None
    cuts: list = field(default_factory=list)
    real_fraction: float = 1.0
    digest: str = ""

    @property
    def n(self) -> int:
        """Number of kept rows."""
        return int(self.t.size)

    @property
    def setpoint_active(self) -> np.ndarray:
        """(n,) bool: rows whose position setpoint is not the all-zero "none yet" value."""
        return np.any(self.setpoint_position != 0.0, axis=1)

    def speed_label(self) -> str | None:
        """``"slow"``, ``"medium"`` or ``"fast"`` when the file name says so, else ``None``."""
        for s in ("slow", "medium", "fast"):
            if f"_{s}" in Path(self.file).name:
                return s
        return None

    def shape(self) -> str:
        """The trajectory's name from the file name (``"trefoil"``, ``"circle"``, ...)."""
        parts = Path(self.file).name.split("_")
        return parts[1] if len(parts) > 2 else Path(self.file).stem


@dataclass(frozen=True)
class Refusal:
    """A file :func:`read_directory` did not read: its name (relative) and the one-line reason."""

    file: str
    reason: str


def controller_hint(path: str) -> str:
    """The firmware controller a path's name says flew it: ``"cf-mellinger"`` or ``"cf-pid"``."""
    low = str(path).replace("\\", "/").lower()
    return "cf-mellinger" if ("mellinger" in low or "_mell" in low) else "cf-pid"


def flight_stem(path: str | Path) -> str:
    """The file name without its flight suffix (``B9_trefoil_slow_rep1`` for ``...rep1.csv.xz``)."""
    name = Path(path).name
    for s in SUFFIXES[::-1]:
        if name.lower().endswith(s):
            return name[:-len(s)]
    return Path(path).stem


def _read_bytes(path: Path, field_: str) -> bytes:
    try:
        if path.is_dir():
            raise InputError(f"{field_}: {path} is a directory, not a flight file")
        low = path.name.lower()
        opener = lzma.open if low.endswith(".xz") else gzip.open if low.endswith(".gz") else open
        with opener(path, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except InputError:
        raise
    except (OSError, EOFError, lzma.LZMAError, ValueError) as err:
        raise InputError(f"{field_}: cannot read {path.name}: {getattr(err, 'strerror', None) or err}") from None
    if len(data) > MAX_FILE_BYTES:
        raise InputError(f"{field_}: {path.name} is larger than {MAX_FILE_BYTES >> 20} MiB")
    return data


def _parse(data: bytes, name: str) -> tuple[list[str], np.ndarray]:
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(f"{name}: not UTF-8 text") from None
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise InputError(f"{name}: empty file (no header)")
    header = [h.strip() for h in lines[0].split(",")]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        more = f" and {len(missing) - 1} more" if len(missing) > 1 else ""
        raise InputError(f"{name}: missing column {missing[0]!r}{more}")
    body = [ln for ln in lines[1:] if ln.strip()]
    if not body:
        raise InputError(f"{name}: no data rows")
    ncol = len(header)
    try:
        # fast path: every cell a number (split, then one conversion); else loadtxt names the problem
        cells = ",".join(body).split(",")
        if len(cells) != ncol * len(body):
            raise ValueError("ragged")
        table = np.array(cells, dtype=float).reshape(len(body), ncol)
    except ValueError:
        table = None
    try:
        if table is None:
            table = np.loadtxt(io.StringIO("\n".join(body)), delimiter=",", dtype=float, ndmin=2)
    except ValueError as err:
        for i, ln in enumerate(body):  # name the first bad line
            cells = ln.split(",")
            if len(cells) != len(header):
                raise InputError(f"{name}: line {i + 2} has {len(cells)} fields, the header {len(header)}") from None
            for j, c in enumerate(cells):
                try:
                    float(c)
                except ValueError:
                    raise InputError(f"{name}: line {i + 2}, column {header[j]!r}: not a number "
                                     f"({c.strip()[:40]!r})") from None
        raise InputError(f"{name}: not a numeric table ({err})") from None
    if table.shape[1] != len(header):
        raise InputError(f"{name}: {table.shape[1]} fields per line, the header {len(header)}")
    return header, table


def _straight_tail(x: np.ndarray, t: np.ndarray) -> int:
    """First row of the exact straight-line tail of ``x`` (n, k) with a non-zero slope, or n.

    Straight against time or against the row number (extrapolators use either); a constant
    tail (a stream that is simply quiet, or zero after landing) is not one.
    """
    n = x.shape[0]
    if n < MIN_RUN + 2:
        return n
    best = n
    for axis in (t[:, None], None):
        d = np.diff(x, axis=0)
        v = d / np.diff(axis, axis=0) if axis is not None else d
        dv = np.abs(np.diff(v, axis=0))
        scale = np.abs(v[1:]) + np.abs(v[:-1])
        tol = 1e-6 * scale + 1e-9 * (1.0 + np.abs(x[2:]))
        lin = np.all(dv <= tol, axis=1)
        k = lin.size
        while k > 0 and lin[k - 1]:
            k -= 1
        start = k  # rows k..n-1 of x lie on one line through row k
        if n - start >= MIN_RUN and np.any(np.abs(v[-1]) > 1e-9 * (1.0 + np.abs(x[-1]))):
            best = min(best, start + 1)  # row `start` is the last real sample the line goes through
    return best


def _held_tail(v: np.ndarray, t: np.ndarray, running: np.ndarray) -> int:
    """First row of a tail of ``v`` held at one value for :data:`HELD_BATTERY` s with the motors running, or n."""
    n = v.size
    k = n - 1
    while k > 0 and v[k - 1] == v[-1]:
        k -= 1
    if t[-1] - t[k] >= HELD_BATTERY and running[k:].mean() > 0.5:
        return k + 1  # row k is the last real sample, held on
    return n


def _runs(mask: np.ndarray):
    """(start, end) of each run of True in a bool array, end exclusive."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def find_cuts(header: list[str], table: np.ndarray) -> list[tuple[int, int, str]]:
    """The runs of rows that are not real, ``(start_row, end_row, reason)`` (module docstring).

    Parameters
    ----------
    header : list of str
        Column names.
    table : (n, k) ndarray
        The file's values as logged (time in s).

    Returns
    -------
    list of (int, int, str)
        Sorted by start; runs may overlap when several reasons hold.
    """
    col = {h: i for i, h in enumerate(header)}
    n = table.shape[0]
    t = table[:, col["t"]]
    cuts: list[tuple[int, int, str]] = []
    finite = np.all(np.isfinite(table[:, [col[c] for c in REQUIRED]]), axis=1)
    for a, b in _runs(~finite):
        cuts.append((a, b, "non-finite values"))
    good = np.flatnonzero(finite)  # the tests run over the finite rows; `good` maps back to file rows
    stops = []
    pwm = table[:, [col[c] for c in _M]]
    vb = table[:, col["pwr_pm_vbat"]]
    if good.size:
        tg = t[good]
        for stream, cols in STREAMS.items():
            k = _straight_tail(table[np.ix_(good, [col[c] for c in cols])], tg)
            if k < good.size:
                stops.append((int(good[k]), f"{stream} stream stopped: extrapolated in a straight line"))
        k = _held_tail(vb[good], tg, np.any(pwm[good] > 0, axis=1))
        if k < good.size:
            stops.append((int(good[k]), f"battery stream stopped: held at {vb[good[-1]]:.3f} V "
                                        f"for {tg[-1] - tg[k - 1]:.1f} s"))
    for k, why in stops:
        cuts.append((k, n, why))
    with np.errstate(invalid="ignore"):
        bad_pwm = np.any((pwm < 0.0) | (pwm > PWM_MAX), axis=1) & finite
        low_v = (vb < BATTERY_FLOOR) & finite
    for a, b in _runs(bad_pwm):
        cuts.append((a, b, "PWM beyond 0..65535"))
    for a, b in _runs(low_v):
        cuts.append((a, b, f"battery below {BATTERY_FLOOR:g} V"))
    return sorted(cuts)


def _quat_to_euler(q: np.ndarray) -> np.ndarray:
    """ZYX roll, pitch, yaw [rad] of scalar-last unit quaternions (n, 4)."""
    x, y, z, w = q.T
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=1)


def _metadata(path: Path) -> dict:
    meta = path.with_name(flight_stem(path) + "_metadata.yaml")
    if not meta.is_file():
        return {}
    import yaml

    try:
        data = yaml.safe_load(meta.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise InputError(f"{meta.name}: not readable YAML ({str(err).splitlines()[0]})") from None
    return data if isinstance(data, dict) else {}


def read_flight(path: str | Path, name: str | None = None) -> RealFlight:
    """One NanoBench flight log in SI units, with its unreal rows cut (module docstring).

    Parameters
    ----------
    path : str or Path
        A ``.csv``, ``.csv.xz`` or ``.csv.gz`` file.
    name : str, optional
        The name recorded in :attr:`RealFlight.file` (default: the file name).

    Returns
    -------
    RealFlight

    Raises
    ------
    InputError
        Unreadable, empty, a missing column, a value that is not a number, time not
        strictly increasing, or no row left that is real; one line naming the file.
    """
    path = Path(path)
    hint = controller_hint(name if name is not None else str(path))
    name = name or path.name
    data = _read_bytes(path, name)
    header, table = _parse(data, name)
    col = {h: i for i, h in enumerate(header)}
    n = table.shape[0]
    t_raw = table[:, col["t"]]
    if not np.all(np.isfinite(t_raw)):
        bad = int(np.flatnonzero(~np.isfinite(t_raw))[0])
        raise InputError(f"{name}: line {bad + 2}: time is not a finite number")
    dt = np.diff(t_raw)
    if np.any(dt <= 0):
        bad = int(np.flatnonzero(dt <= 0)[0]) + 1
        raise InputError(f"{name}: line {bad + 2}: time does not increase ({t_raw[bad - 1]!r} then {t_raw[bad]!r})")
    cuts = find_cuts(header, table)
    keep = np.ones(n, dtype=bool)
    for a, b, _ in cuts:
        keep[a:b] = False
    if not keep.any():
        raise InputError(f"{name}: no real rows ({cuts[0][2]})")
    rows = np.flatnonzero(keep)
    x = table[rows]

    def c(*names):
        return x[:, [col[k] for k in names]]

    deg = math.pi / 180.0
    q = c("qx", "qy", "qz", "qw")
    est_euler = c("att_stateEstimate_roll", "att_stateEstimate_pitch", "att_stateEstimate_yaw") * deg
    est_euler[:, 1] = -est_euler[:, 1]  # the log's legacy pitch sign (facts sheet 6)
    pos = c("px", "py", "pz")
    takeoff, landing = _airborne(pos[:, 2])
    return RealFlight(
        file=name, t=x[:, col["t"]] - t_raw[0], position=pos, quaternion=q,
        euler=c("roll", "pitch", "yaw") * deg, velocity=c("vx", "vy", "vz"),
        gyro=c("imu_gyro_x", "imu_gyro_y", "imu_gyro_z"),
        specific_force=c("imu_acc_x", "imu_acc_y", "imu_acc_z") * G_LOG,
        pwm=c(*_M), vbat=x[:, col["pwr_pm_vbat"]].copy(),
        estimate_position=c("est_stateEstimate_x", "est_stateEstimate_y", "est_stateEstimate_z"),
        estimate_velocity=c("est_stateEstimate_vx", "est_stateEstimate_vy", "est_stateEstimate_vz"),
        estimate_acceleration=c("est_stateEstimate_ax", "est_stateEstimate_ay", "est_stateEstimate_az") * G_LOG,
        estimate_euler=est_euler,
        setpoint_position=c("sp_ctrltarget_x", "sp_ctrltarget_y", "sp_ctrltarget_z"),
        setpoint_yaw_raw=x[:, col["sp_ctrltarget_yaw"]].copy(),
        pid_outputs=c("pid_controller_roll", "pid_controller_pitch", "pid_controller_yaw",
                      "pid_controller_cmd_thrust"),
        controller_hint=hint,
        metadata=_metadata(path), rows=rows, n_rows=n, takeoff_index=takeoff, landing_index=landing,
        cuts=cuts, real_fraction=rows.size / n, digest=hashlib.sha256(data).hexdigest())


def _airborne(z: np.ndarray) -> tuple[int | None, int | None]:
    ground = float(np.median(z[:min(20, z.size)]))
    up = np.flatnonzero(z > ground + AIRBORNE)
    if up.size == 0:
        return None, None
    return int(up[0]), int(up[-1]) + 1


def flight_files(directory: str | Path) -> list[Path]:
    """Every flight file below ``directory`` (recursively), sorted by relative path."""
    root = Path(directory)
    out = []
    for dirpath, _dirs, files in os.walk(root):
        for f in files:
            if f.lower().endswith(SUFFIXES):
                out.append(Path(dirpath) / f)
    return sorted(out, key=lambda p: p.relative_to(root).as_posix())


def read_directory(directory: str | Path) -> tuple[list[RealFlight], list[Refusal]]:
    """Every flight below ``directory``, and the files refused (with their one-line reason).

    Parameters
    ----------
    directory : str or Path

    Returns
    -------
    flights : list of RealFlight
        ``file`` relative to ``directory`` (``/``-separated).
    refusals : list of Refusal

    Raises
    ------
    InputError
        ``directory`` is not a directory.
    """
    root = Path(directory)
    if not root.is_dir():
        raise InputError(f"--data: {directory} is not a directory")
    flights, refused = [], []
    for p in flight_files(root):
        rel = p.relative_to(root).as_posix()
        try:
            flights.append(read_flight(p, name=rel))
        except InputError as err:
            refused.append(Refusal(rel, str(err)))
    return flights, refused


def shipped_data() -> Path:
    """The folder of the flights fxtquad ships (NanoBench, BSD-3; its README gives the citation)."""
    return Path(__file__).resolve().parent / "data" / "nanobench"

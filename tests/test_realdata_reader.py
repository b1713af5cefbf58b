"""The real-flight reader: SI units, refusals in one line, and the unreal rows it cuts.

Synthetic files written here exercise each failure mode with a known answer; the shipped
NanoBench files check the reader against what their README says is wrong with them.
"""

import math
import subprocess
import sys

import numpy as np
import pytest

from fxtquad.errors import InputError
from fxtquad.realdata import REQUIRED, read_directory, read_flight, shipped_data
from fxtquad.realdata.reader import G_LOG

N = 600  # rows of a synthetic flight (6 s at 100 Hz)


def synthetic(seed=0, n=N):
    """A noisy hover log as a header and an (n, k) table, every column of a NanoBench file."""
    rng = np.random.default_rng(seed)
    cols = list(REQUIRED)
    x = {c: rng.normal(0.0, 1e-3, n) for c in cols}
    t0 = 1772681429.42
    x["t"] = t0 + 0.01 * np.arange(n) + rng.uniform(-1e-4, 1e-4, n)
    x["pz"] = 1.0 + rng.normal(0.0, 1e-3, n)
    x["pz"][:100] = np.linspace(0.05, 1.0, 100) + rng.normal(0.0, 1e-4, 100)
    x["qw"] = np.ones(n)
    x["qz"] = np.full(n, math.sin(0.15))
    x["qw"] = np.full(n, math.cos(0.15))
    x["yaw"] = np.full(n, math.degrees(0.3))
    x["att_stateEstimate_pitch"] = np.full(n, -2.0)  # legacy sign: +2 deg standard pitch
    x["imu_acc_z"] = 1.0 + rng.normal(0.0, 0.01, n)
    for m in range(1, 5):
        x[f"motor_motor_m{m}"] = 40000.0 + rng.normal(0.0, 300.0, n)
    x["pwr_pm_vbat"] = np.repeat(3.9 - 0.001 * np.arange(n // 10 + 1), 10)[:n] + rng.normal(0, 1e-3, n).round(3)
    x["sp_ctrltarget_z"] = np.ones(n)
    return cols, np.column_stack([x[c] for c in cols])


def write(path, cols, table, fmt="%.9f"):
    with open(path, "w") as fh:
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, table, delimiter=",", fmt=fmt)
    return path


def test_units_and_fields_of_a_clean_file(tmp_path):
    cols, tab = synthetic()
    f = read_flight(write(tmp_path / "B1_hover_slow_rep1.csv", cols, tab))
    c = {k: i for i, k in enumerate(cols)}
    assert f.n == N and f.cuts == [] and f.real_fraction == 1.0
    assert f.t[0] == 0.0 and np.allclose(f.t, tab[:, 0] - tab[0, 0], atol=1e-9)
    assert np.allclose(f.specific_force[:, 2], tab[:, c["imu_acc_z"]] * 9.81)
    assert np.allclose(f.euler[:, 2], 0.3) and np.allclose(f.estimate_euler[:, 1], math.radians(2.0))
    assert f.controller_hint == "cf-pid" and f.metadata == {}
    assert f.takeoff_index is not None and 0 < f.takeoff_index < 100 and f.landing_index == N
    assert f.quaternion.shape == (N, 4) and f.pwm.shape == (N, 4) and f.vbat.shape == (N,)


def test_controller_hint_from_folder_or_name(tmp_path):
    cols, tab = synthetic()
    (tmp_path / "mellinger").mkdir()
    write(tmp_path / "mellinger" / "B9_a.csv", cols, tab)
    write(tmp_path / "B5_helix_fast_mell_rep1.csv", cols, tab)
    write(tmp_path / "B5_helix_fast_rep1.csv", cols, tab)
    flights, refused = read_directory(tmp_path)
    assert refused == []
    assert {f.file: f.controller_hint for f in flights} == {
        "B5_helix_fast_mell_rep1.csv": "cf-mellinger", "B5_helix_fast_rep1.csv": "cf-pid",
        "mellinger/B9_a.csv": "cf-mellinger"}


def test_metadata_and_compressed_files(tmp_path):
    import lzma

    cols, tab = synthetic()
    plain = write(tmp_path / "p.csv", cols, tab)
    (tmp_path / "B2_x_rep1.csv.xz").write_bytes(lzma.compress(plain.read_bytes()))
    (tmp_path / "B2_x_rep1_metadata.yaml").write_text("battery_voltage_start: 4.0\nparams:\n  radius_m: 1.0\n")
    f = read_flight(tmp_path / "B2_x_rep1.csv.xz")
    assert f.metadata["params"]["radius_m"] == 1.0
    assert np.array_equal(f.position, read_flight(plain).position)


@pytest.mark.parametrize("mutate, words", [
    (lambda cols, tab: (cols[:5] + cols[6:], np.delete(tab, 5, axis=1)), "missing column"),
    (lambda cols, tab: (cols, tab[:0]), "no data rows"),
    (lambda cols, tab: (cols, np.flipud(tab)), "time does not increase"),
])
def test_malformed_files_are_refused_in_one_line(tmp_path, mutate, words):
    cols, tab = mutate(*synthetic())
    p = write(tmp_path / "bad.csv", cols, tab)
    with pytest.raises(InputError, match=words) as err:
        read_flight(p)
    assert "\n" not in str(err.value) and "bad.csv" in str(err.value)


def test_empty_and_non_numeric_files(tmp_path):
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(InputError, match="empty"):
        read_flight(tmp_path / "empty.csv")
    cols, tab = synthetic()
    p = write(tmp_path / "text.csv", cols, tab)
    lines = p.read_text().splitlines()
    cells = lines[7].split(",")
    cells[3] = "abc"
    lines[7] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=rf"line 8, column '{cols[3]}': not a number") as err:
        read_flight(p)
    assert "\n" not in str(err.value)


def test_directory_records_refusals_and_keeps_going(tmp_path):
    cols, tab = synthetic()
    write(tmp_path / "a_good.csv", cols, tab)
    (tmp_path / "b_empty.csv").write_text("")
    write(tmp_path / "c_good.csv", cols, tab)
    flights, refused = read_directory(tmp_path)
    assert [f.file for f in flights] == ["a_good.csv", "c_good.csv"]
    assert [r.file for r in refused] == ["b_empty.csv"] and "empty" in refused[0].reason


def _tail_from(tab, k, cols, names, slope):
    """Rows k.. of the named columns carried on in a straight line from row k - 1 (an extrapolator)."""
    c = [cols.index(nm) for nm in names]
    t = tab[:, 0]
    for j, s in zip(c, slope):
        tab[k:, j] = tab[k - 1, j] + s * (t[k:] - t[k - 1])
    return tab


@pytest.mark.parametrize("names, slope, reason", [
    (["motor_motor_m1", "motor_motor_m2", "motor_motor_m3", "motor_motor_m4"], [5e4, 2e4, 1e4, 3e4], "motor stream"),
    (["sp_ctrltarget_x", "sp_ctrltarget_y", "sp_ctrltarget_z"], [0.7, -0.6, 0.4], "setpoint stream"),
    (["imu_acc_x", "imu_acc_y", "imu_acc_z", "imu_gyro_x", "imu_gyro_y", "imu_gyro_z"], [0.1] * 6, "imu stream"),
])
def test_a_stopped_stream_is_cut_from_where_it_stopped(tmp_path, names, slope, reason):
    cols, tab = synthetic()
    k = 400
    tab = _tail_from(tab, k, cols, names, slope)
    f = read_flight(write(tmp_path / "x.csv", cols, tab))
    assert any(r.startswith(reason) and (a, b) == (k, N) for a, b, r in f.cuts), f.cuts
    assert f.n == k and f.rows[-1] == k - 1 and f.real_fraction == pytest.approx(k / N)


def test_pwm_beyond_range_and_battery_floor_are_cut(tmp_path):
    cols, tab = synthetic()
    tab[200:205, cols.index("motor_motor_m3")] = 70000.0  # an isolated run, mid-flight
    tab[300:310, cols.index("pwr_pm_vbat")] = 1.5
    f = read_flight(write(tmp_path / "x.csv", cols, tab))
    assert (200, 205, "PWM beyond 0..65535") in f.cuts
    assert (300, 310, "battery below 2 V") in f.cuts
    assert f.n == N - 15 and not np.isin(np.r_[200:205, 300:310], f.rows).any()
    assert f.pwm.max() <= 65535 and f.vbat.min() >= 2.0


def test_a_held_battery_with_motors_running_is_a_stopped_stream(tmp_path):
    cols, tab = synthetic()
    tab[250:, cols.index("pwr_pm_vbat")] = tab[249, cols.index("pwr_pm_vbat")]
    f = read_flight(write(tmp_path / "x.csv", cols, tab))
    assert any(r.startswith("battery stream stopped: held") for _, _, r in f.cuts)
    assert f.n == 250


def test_a_quiet_constant_tail_is_not_a_stopped_stream(tmp_path):
    cols, tab = synthetic()
    tab[500:, cols.index("sp_ctrltarget_x")] = 0.0  # landed: setpoint zero, motors off
    for m in range(1, 5):
        tab[500:, cols.index(f"motor_motor_m{m}")] = 0.0
    f = read_flight(write(tmp_path / "x.csv", cols, tab))
    assert f.cuts == [] and f.n == N


def test_a_straight_line_setpoint_mid_flight_is_real(tmp_path):
    cols, tab = synthetic()
    j = cols.index("sp_ctrltarget_x")
    tab[100:500, j] = np.linspace(0.0, 1.0, 400)  # a linear ramp that ends before the file does
    tab[500:, j] = 1.0 + np.random.default_rng(1).normal(0, 1e-3, N - 500)
    f = read_flight(write(tmp_path / "x.csv", cols, tab))
    assert f.cuts == []


def test_shipped_flights_cut_where_their_streams_stopped():
    root = shipped_data()
    fr = read_flight(root / "paired-trefoil/mellinger/B9_trefoil_fast_rep2.csv.xz",
                     name="paired-trefoil/mellinger/B9_trefoil_fast_rep2.csv.xz")
    assert fr.controller_hint == "cf-mellinger"
    # PWM passes 65535 at row 1687, but the motors ran off in a straight line from row 1672
    assert fr.n == 1671 and any(a == 1687 and r.startswith("PWM beyond") for a, _, r in fr.cuts)
    assert fr.real_fraction < 0.5 and fr.pwm.max() <= 65535
    clean = read_flight(root / "paired-trefoil/pid/B9_trefoil_slow_rep1.csv.xz")
    assert clean.cuts == [] and clean.n == 2012
    # the accelerometer hovers near 1 g; the file's first row is already lifting off
    assert abs(np.median(clean.specific_force[:, 2]) - G_LOG) < 0.3
    assert np.median(np.abs(clean.position - clean.setpoint_position)) < 0.5


def test_shipped_data_has_its_licence_and_stays_small():
    root = shipped_data()
    assert "BSD 3-Clause" in (root / "LICENSE").read_text()
    assert "2603.09908" in (root / "README.md").read_text()
    size = sum(p.stat().st_size for p in root.rglob("*") if p.is_file())
    assert size <= 25e6


def test_read_directory_of_a_file_is_refused():
    with pytest.raises(InputError, match="not a directory"):
        read_directory(shipped_data() / "LICENSE")

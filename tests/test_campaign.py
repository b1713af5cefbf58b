"""Campaigns: seeds by index, a store equal for any worker count, resume after SIGKILL, replay, export."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from fxtquad.campaign import campaign_from_data, load_campaign, shipped_campaigns
from fxtquad.campaign.runner import fly_sample, replay, run_campaign, same_value
from fxtquad.campaign.spec import flight_seed, metric_names
from fxtquad.campaign.store import Store
from fxtquad.cli import app
from fxtquad.errors import InputError
from fxtquad.simulation import simulate

FXTQUAD = Path(sys.executable).with_name("fxtquad")
runner = CliRunner()

SMALL = """
[campaign]
name = "small"
base = "spiral"
controllers = ["fxt-ibs", "pid"]
samples = 3
seed = 2026
metrics = ["x_rms", "failed"]
[set]
"scenario.duration" = 0.5
"output.log_every" = 5
[grid]
"wind.turbulence" = ["dryden"]
"wind.intensity" = ["light", "severe"]
"actuators" = ["paper", "paper-limited"]
[random]
"vehicle.m" = { uniform = [0.24, 0.29] }
"initial.position" = { normal = { mean = [0.0, 8.0, -8.0], std = [0.5, 0.5, 0.5] } }
"model.mass_scale" = { choice = [0.9, 1.0, 1.1] }
"""


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def assert_one_line(res, field):
    assert res.exit_code == 2, (res.exit_code, res.output)
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {field}"), res.stderr
    assert "Traceback" not in res.output


@pytest.fixture(scope="module")
def small_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("campaign") / "small.toml"
    path.write_text(SMALL)
    return path


@pytest.fixture(scope="module")
def small(small_file):
    return load_campaign(small_file)


@pytest.fixture(scope="module")
def local_store(small, tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "c"
    res = run_campaign(small, out, workers=1)
    assert res.complete and res.flown == small.size == 24
    return out


def rows_without_wall_time(out):
    st = Store.open(out)
    try:
        return [{k: v for k, v in r.items() if k != "wall_time"} for r in st.rows()]
    finally:
        st.close()


def assert_same_rows(a, b):
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert ra.keys() == rb.keys()
        for k in ra:
            if isinstance(ra[k], float):
                assert same_value(ra[k], rb[k]), (ra["sample"], k, ra[k], rb[k])
            else:
                assert ra[k] == rb[k], (ra["sample"], k)


# --- seeds and numbering ------------------------------------------------------------------
def test_seed_sequence_by_index_equals_spawning():
    # numpy's parallel-RNG guide: SeedSequence(root, spawn_key=(k,)) is the k-th spawned child
    root = 2026
    children = np.random.SeedSequence(root).spawn(6)
    for k, child in enumerate(children):
        direct = np.random.SeedSequence(root, spawn_key=(k,))
        assert np.array_equal(direct.generate_state(4), child.generate_state(4))
        grand = child.spawn(2)
        for j in range(2):
            assert np.array_equal(np.random.SeedSequence(root, spawn_key=(k, j)).generate_state(4),
                                  grand[j].generate_state(4))
    word = np.random.SeedSequence(root, spawn_key=(3, 1)).generate_state(1, np.uint64)[0]
    assert flight_seed(root, 3) == int(word) >> 1


def test_numbering_and_draws(small):
    assert small.size == 2 * 4 * 3
    seen = set()
    for k in range(small.size):
        c, p, s = small.decode(k)
        assert small.index(c, p, s) == k
        seen.add((c, p, s))
    assert len(seen) == small.size
    # controller outermost, then grid point (row-major over the axes in file order), then sample
    assert small.decode(13) == (1, 0, 1)
    smp = small.sample(13)
    assert smp.controller == "pid" and smp.grid == {"wind.turbulence": "dryden", "wind.intensity": "light",
                                                    "actuators": "paper"}
    # the draws of flight K come from SeedSequence(seed, spawn_key=(K, 0)), in [random] order
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(2026, spawn_key=(13, 0))))
    m = rng.uniform(0.24, 0.29)
    pos = rng.normal([0.0, 8.0, -8.0], [0.5, 0.5, 0.5])
    scale = [0.9, 1.0, 1.1][rng.integers(3)]
    assert smp.params == {"vehicle.m": m, "initial.position": list(pos), "model.mass_scale": scale}
    sc = smp.scenario
    assert sc.vehicle.m == m and list(sc.initial.position) == list(pos) and sc.model.mass_scale == scale
    assert sc.scenario.seed == flight_seed(2026, 13) and sc.scenario.duration == 0.5
    assert sc.wind.intensity == "light" and sc.wind.turbulence == "dryden"
    # "actuators" = a preset name takes that preset's motors, the rest of the vehicle stays
    lim = small.sample(small.index(0, 1, 0)).scenario
    assert lim.actuators.time_constant == 0.05 and lim.actuators.force_min == 0.0
    assert lim.vehicle.preset == "paper"


# --- the store ---------------------------------------------------------------------------
def test_store_rows_are_simulate_bit_for_bit(small, local_store):
    # bit for bit simulate() with online metrics (what replay flies), and the default
    # metrics from the time series to 1e-12 relative (the batch engine's contract)
    rows = {r["sample"]: r for r in rows_without_wall_time(local_store)}
    assert sorted(rows) == list(range(small.size))
    for k in (0, 7, 13, 23):
        s = small.sample(k)
        ref = simulate(s.scenario, s.controller, online_metrics=True)
        series = simulate(s.scenario, s.controller).metrics
        r = rows[k]
        assert r["status"] == ref.status.value and r["seed"] == s.seed and r["controller"] == s.controller
        assert r["message"] == ref.message
        assert json.loads(r["params"]) == s.params and json.loads(r["grid"]) == s.grid
        for m in metric_names():
            assert same_value(r[m], ref.metrics[m]), (k, m)
            a, b = float(r[m]), float(series[m])
            assert same_value(a, b) or abs(a - b) <= 1e-12 * abs(b), (k, m, a, b)
    # the limited motors make a difference the store can see
    assert any(r["saturation_share"] > 0 for r in rows.values())


def test_store_is_identical_for_any_workers_and_chunking(small, local_store, tmp_path):
    out = tmp_path / "two"
    res = run_campaign(small, out, workers=2, chunk=5)
    assert res.complete
    assert_same_rows(rows_without_wall_time(local_store), rows_without_wall_time(out))


def test_changed_campaign_is_refused_unless_new(small_file, local_store, tmp_path):
    import shutil

    out = tmp_path / "c"
    shutil.copytree(local_store, out)
    changed = tmp_path / "changed.toml"
    changed.write_text(SMALL.replace("samples = 3", "samples = 2"))
    res = invoke("campaign", "run", changed, "--out", out, "--quiet", "--no-report")
    assert_one_line(res, "--out")
    assert "--new" in res.stderr
    assert Store.open(out).count() == 24  # untouched
    res = invoke("campaign", "run", changed, "--out", out, "--quiet", "--no-report", "--new", "--workers", "1")
    assert res.exit_code == 0, res.output
    assert Store.open(out).count() == 16


@pytest.mark.parametrize("kill_after", [0.3, pytest.param(1.5, marks=pytest.mark.slow)])
def test_sigkill_then_resume_loses_nothing_and_repeats_nothing(small_file, local_store, tmp_path, kill_after):
    out = tmp_path / "killed"
    cmd = [str(FXTQUAD), "campaign", "run", str(small_file), "--out", str(out), "--quiet", "--no-report",
           "--workers", "2", "--chunk", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    # kill once the store exists and (for the later kill) holds some flights, at a random moment
    deadline = time.monotonic() + 120
    while not (out / "campaign.sqlite").exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(kill_after * np.random.default_rng().uniform(0.5, 1.5))
    os.killpg(proc.pid, signal.SIGKILL)  # the command and its worker processes, mid-chunk
    proc.wait()
    before = Store.open(out).count() if (out / "campaign.sqlite").exists() else 0
    assert before < 24 or proc.returncode == 0
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert f"{24 - before} flights flown" in done.stdout, (before, done.stdout)
    assert_same_rows(rows_without_wall_time(local_store), rows_without_wall_time(out))


# --- replay and export -------------------------------------------------------------------
def test_replay_writes_the_flight_and_matches_the_store(local_store, tmp_path):
    out = tmp_path / "k7"
    res = invoke("campaign", "replay", local_store, "--sample", 7, "--out", out)
    assert res.exit_code == 0, res.output
    assert "bit for bit" in res.stdout
    stored = json.loads((out / "metrics.json").read_text())["metrics"]
    row = next(r for r in Store.open(local_store).rows() if r["sample"] == 7)
    assert stored["x_rms"] == row["x_rms"]
    rows = (out / "timeseries.csv").read_text().splitlines()
    assert len(rows) == 1 + 500 // 5 + 1  # header + every 5th of 500 steps + the last
    rep = replay(local_store, 7)
    assert rep.differ == [] and rep.sample.index == 7
    res = invoke("campaign", "replay", local_store, "--sample", 24, "--out", tmp_path / "no")
    assert_one_line(res, "--sample")


def test_export_csv_and_parquet(local_store, tmp_path):
    res = invoke("campaign", "export", local_store, "--format", "csv", "--out", tmp_path / "f.csv")
    assert res.exit_code == 0, res.output
    with open(tmp_path / "f.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    st = Store.open(local_store).rows()
    assert len(rows) == 24
    assert float(rows[13]["x_rms"]) == st[13]["x_rms"]
    assert rows[13]["grid.wind.intensity"] == "light"
    assert float(rows[13]["param.initial.position[2]"]) == json.loads(st[13]["params"])["initial.position"][2]
    pq = pytest.importorskip("pyarrow.parquet")
    res = invoke("campaign", "export", local_store, "--format", "parquet", "--out", tmp_path / "f.parquet")
    assert res.exit_code == 0, res.output
    table = pq.read_table(tmp_path / "f.parquet").to_pylist()
    assert [r["sample"] for r in table] == list(range(24))
    assert table[13]["x_rms"] == st[13]["x_rms"]
    assert_one_line(invoke("campaign", "export", local_store, "--format", "xlsx"), "--format")


def test_parquet_without_pyarrow_is_one_line(local_store, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_pyarrow(name, *a, **kw):
        if name.startswith("pyarrow"):
            raise ImportError(name)
        return real(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", no_pyarrow)
    res = invoke("campaign", "export", local_store, "--format", "parquet")
    assert_one_line(res, "--format")
    assert "pyarrow" in res.stderr


# --- bad campaign files ---------------------------------------------------------------------
BAD = {
    "no-campaign": ("[grid]\n", "campaign"),
    "unknown-table": (SMALL + "[extra]\na = 1\n", "extra"),
    "unknown-key": (SMALL.replace('name = "small"', 'name = "small"\nfoo = 1'), "campaign.foo"),
    "missing-samples": (SMALL.replace("samples = 3\n", ""), "campaign.samples"),
    "zero-samples": (SMALL.replace("samples = 3", "samples = 0"), "campaign.samples"),
    "bad-seed": (SMALL.replace("seed = 2026", "seed = -1"), "campaign.seed"),
    "bad-controller": (SMALL.replace('"pid"]', '"nope"]'), "campaign.controllers"),
    "bad-metric": (SMALL.replace('"failed"]', '"nope"]'), "campaign.metrics"),
    "bad-base": (SMALL.replace('base = "spiral"', 'base = "nowhere"'), "campaign.base"),
    "bad-path": (SMALL.replace('"vehicle.m" =', '"vehicel.m" ='), "random.vehicel.m"),
    "bad-dist": (SMALL.replace("uniform = [0.24, 0.29]", "gamma = [1, 2]"), "random.vehicle.m"),
    "reversed-uniform": (SMALL.replace("uniform = [0.24, 0.29]", "uniform = [0.29, 0.24]"), "random.vehicle.m"),
    "bad-grid-value": (SMALL.replace('"severe"]', '"hurricane"]'), "flight"),
    "grid-not-list": (SMALL.replace('["light", "severe"]', '"light"'), "grid.wind.intensity"),
    "twice": (SMALL.replace('[random]', '[random]\n"actuators.time_constant" = { uniform = [0.0, 0.1] }'),
              "actuators"),
    "not-toml": ("[campaign\n", "campaign"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_campaign_files_are_one_line_exit_2(name, tmp_path):
    text, field = BAD[name]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    res = invoke("campaign", "run", path, "--out", out, "--quiet")
    assert_one_line(res, field)
    assert not out.exists()
    with pytest.raises(InputError):
        load_campaign(path)


def test_unknown_campaign_name(tmp_path):
    assert "robustness" in shipped_campaigns()
    assert_one_line(invoke("campaign", "run", "nope", "--out", tmp_path / "o"), "campaign")


def test_grid_tables_with_labels_and_off():
    data = {"campaign": {"name": "t", "base": "windy-spiral", "controllers": ["pid"], "samples": 1},
            "set": {"scenario.duration": 0.1},
            "grid": {"sensors": {"off": "off", "mocap": {"rate": 100.0, "position_noise": 0.01}}}}
    camp = campaign_from_data(data)
    off, on = camp.sample(0), camp.sample(1)
    assert off.grid == {"sensors": "off"} and off.scenario.sensors is None
    assert on.grid == {"sensors": "mocap"} and on.scenario.sensors.rate == 100.0
    assert on.scenario.sensors.position_noise == 0.01 and on.scenario.sensors.velocity_noise == 0.0
    assert off.scenario.wind.mean == [3.0, 0.0, 0.0]  # the rest of the base stays
    row = fly_sample(camp, 1)
    assert row["status"] == "completed" and math.isfinite(row["x_rms"])


# --- the report ------------------------------------------------------------------------------
def test_wilson_interval_is_the_closed_form():
    from fxtquad.campaign.report import wilson

    z = 1.959963984540054
    for k, n in ((0, 10), (7, 10), (90, 100), (100, 100)):
        p = k / n
        mid = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        assert wilson(k, n) == pytest.approx([mid - half, mid + half], abs=1e-12)
    assert all(math.isnan(v) for v in wilson(0, 0))


def test_describe_statistics_and_bootstrap_intervals():
    from fxtquad.campaign.report import describe

    rng = np.random.default_rng(5)
    x = rng.normal(3.0, 2.0, size=400)
    d = describe(list(x) + [math.inf, math.nan], np.random.default_rng(1))
    assert d["n"] == 400
    assert d["mean"] == pytest.approx(np.mean(x), rel=1e-14) and d["median"] == pytest.approx(np.median(x), rel=1e-14)
    assert d["p95"] == pytest.approx(np.quantile(x, 0.95), rel=1e-14)
    assert d["cvar90"] == pytest.approx(np.mean(np.sort(x)[-40:]), rel=1e-14)
    # the bootstrap interval of the mean is close to the normal-theory one, mean +- 1.96 s / sqrt(n)
    half = 1.96 * np.std(x, ddof=1) / math.sqrt(400)
    lo, hi = d["mean_ci"]
    assert lo < d["mean"] < hi
    assert (hi - lo) / 2 == pytest.approx(half, rel=0.15)
    one = describe([2.0, 2.0], np.random.default_rng(0))
    assert one["cvar90_ci"] == [2.0, 2.0]


@pytest.fixture(scope="module")
def report(local_store):
    res = invoke("campaign", "report", local_store)
    assert res.exit_code == 0, res.output
    return local_store


def test_summary_counts_match_the_store(report, small):
    s = json.loads((report / "summary.json").read_text())
    rows = Store.open(report).rows()
    assert s["size"] == s["stored"] == 24 and len(s["cells"]) == 8
    for cell in s["cells"]:
        rs = [r for r in rows if r["controller"] == cell["controller"] and r["point"] == cell["point"]]
        assert cell["n"] == len(rs) == 3
        assert cell["failed"] == sum(r["failed"] == 1.0 for r in rs)
        xr = [r["x_rms"] for r in rs]
        assert cell["metrics"]["x_rms"]["median"] == pytest.approx(float(np.median(xr)), rel=1e-14)
    ax = s["by_axis"]["actuators"]
    for c in small.controllers:
        for lab in ("paper", "paper-limited"):
            rs = [r for r in rows if r["controller"] == c and json.loads(r["grid"])["actuators"] == lab]
            assert ax[c][lab]["n"] == len(rs) == 6
            assert ax[c][lab]["failure_rate"] == sum(r["failed"] == 1.0 for r in rs) / 6
    # worst first: failed flights, then by the first metric
    key = s["worst_by"]
    assert key == "x_rms" and len(s["worst"]) == 10
    ranked = sorted(rows, key=lambda r: (r["failed"] == 1.0, r[key]), reverse=True)[:10]
    assert [w["sample"] for w in s["worst"]] == [r["sample"] for r in ranked]
    assert s["worst"][0]["replay"] == f"fxtquad campaign replay {report} --sample {ranked[0]['sample']} " \
                                      f"--out replay-{ranked[0]['sample']}"


def test_report_html_is_offline_and_complete(report):
    page = (report / "report.html").read_text()
    assert "http://" not in page and "https://" not in page
    for sid in ("headline", "metric-x_rms", "failure-by-axis", "worst"):
        assert f'id="{sid}"' in page
    assert page.count("data:image/png;base64,") == len(json.loads((report / "summary.json").read_text())["metrics"]) + 1
    assert "fxtquad campaign replay" in page and "Wilson" in page


CHROMIUM = Path("/usr/bin/chromium")


@pytest.mark.skipif(not CHROMIUM.exists() and not os.environ.get("FXTQUAD_REQUIRE_BROWSER"),
                    reason="needs /usr/bin/chromium (CI installs it and sets FXTQUAD_REQUIRE_BROWSER)")
def test_campaign_report_renders_in_headless_chromium(report, tmp_path):
    cmd = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={tmp_path / 'profile'}", "--dump-dom", "--virtual-time-budget=5000",
           (report / "report.html").resolve().as_uri()]
    dom = subprocess.run(cmd, capture_output=True, text=True, timeout=120).stdout
    assert 'id="headline"' in dom and "<table" in dom
    assert dom.count("<img") >= 3


# --- Dask ------------------------------------------------------------------------------------
def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A real ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1, always stopped."""
    pytest.importorskip("distributed")
    dask_exe = Path(sys.executable).with_name("dask")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = tmp_path_factory.mktemp("dask")
    procs = []
    # the workers import what the campaigns name: fxtquad, and the user laws of tests/userlaws.py
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(Path(__file__).parent),
                                                                   os.environ.get("PYTHONPATH")) if p)}
    try:
        procs.append(subprocess.Popen([str(dask_exe), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                       "--no-dashboard"], stdout=open(logs / "s.log", "w"), stderr=subprocess.STDOUT))
        for i in range(2):
            procs.append(subprocess.Popen([str(dask_exe), "worker", address, "--nthreads", "1", "--no-dashboard",
                                           "--local-directory", str(logs / f"w{i}")],
                                          stdout=open(logs / f"w{i}.log", "w"), stderr=subprocess.STDOUT, env=env))
        from distributed import Client

        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)
        yield address
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs[::-1]:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_dask_cluster_fills_the_same_store(small_file, local_store, dask_cluster, tmp_path):
    out = tmp_path / "dask"
    res = invoke("campaign", "run", small_file, "--out", out, "--dask", dask_cluster, "--chunk", "5", "--quiet",
                 "--no-report")
    assert res.exit_code == 0, res.output
    assert_same_rows(rows_without_wall_time(local_store), rows_without_wall_time(out))


def test_dask_workers_fly_controllers_written_in_python(dask_cluster, tmp_path):
    path = tmp_path / "py.toml"
    path.write_text('[campaign]\nname = "py"\nbase = "spiral"\ncontrollers = ["userlaws:PythonPD", "userlaws:pd_kernel"]\n'
                    'samples = 2\n[set]\n"scenario.duration" = 0.3\n')
    res = invoke("campaign", "run", path, "--out", tmp_path / "d", "--dask", dask_cluster, "--chunk", "1", "--quiet",
                 "--no-report")
    assert res.exit_code == 0, res.output
    rows = rows_without_wall_time(tmp_path / "d")
    camp = load_campaign(path)
    for r in rows:
        s = camp.sample(r["sample"])
        assert r["x_rms"] == simulate(s.scenario, s.controller, online_metrics=True).metrics["x_rms"]
    assert [r["x_rms"] for r in rows[:2]] == [r["x_rms"] for r in rows[2:]]  # the same law, Python and compiled


def test_unreachable_dask_scheduler_is_one_line(small_file, tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    from fxtquad.campaign import runner as campaign_runner

    monkeypatch.setattr(campaign_runner, "DASK_TIMEOUT", "1s")
    res = invoke("campaign", "run", small_file, "--out", tmp_path / "o", "--dask", f"tcp://127.0.0.1:{_free_port()}",
                 "--quiet", "--no-report")
    assert_one_line(res, "--dask")
    assert not (tmp_path / "o").exists()


def _terminal_signals():
    """In the child before exec: SIGINT handled by default and no signal blocked."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_SETMASK, [])


def _stored(db) -> int:
    """Flights in a campaign store being written, read without waiting (0 while it is created)."""
    import sqlite3

    if not db.is_file():
        return 0
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=0.05)
        try:
            return con.execute("SELECT COUNT(*) FROM flights").fetchone()[0]
        finally:
            con.close()
    except sqlite3.Error:  # not created yet, or locked this instant
        return 0


def test_ctrl_c_stops_after_committing_and_says_how_to_resume(tmp_path):
    path = tmp_path / "longer.toml"
    # 480 flights, so that the run outlasts the watch for its first stored flights and the
    # interrupt whatever the machine's load (160 flights were all flown within 0.7 s of the first
    # commit, before the Ctrl-C landed, even at 20 s each: most flights on paper-limited end early)
    path.write_text(SMALL.replace("samples = 3", "samples = 60"))
    out = tmp_path / "c"
    cmd = [str(FXTQUAD), "campaign", "run", str(path), "--out", str(out), "--quiet", "--no-report",
           "--workers", "2", "--chunk", "2"]
    # started as from a terminal: Ctrl-C delivered and handled, whatever an earlier test in this
    # worker left in its signal disposition or mask (both pass through exec to the child)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_terminal_signals)
    db = out / "campaign.sqlite"
    deadline = time.monotonic() + 300
    seen = 0
    while time.monotonic() < deadline and proc.poll() is None:
        seen = _stored(db)
        if seen >= 4:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 130, (stdout, stderr, f"the watch saw {seen} stored flights")
    n = Store.open(out).count()
    assert 4 <= n < 480
    assert stderr.strip() == f"interrupted (Ctrl-C): {n} of 480 flights stored in {out}; resume with: " \
                             f"fxtquad campaign run {path} --out {out}"
    # what was committed is whole flights, and the rest follows on the next run
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0 and f"{480 - n} flights flown" in done.stdout, done.stdout + done.stderr


def test_documented_example_and_shipped_campaign_parse():
    import re
    import tomllib

    from fxtquad.control import REGISTRY

    doc = (Path(__file__).resolve().parents[1] / "docs" / "campaigns.md").read_text()
    example = re.search(r"```toml\n(.*?)```", doc, re.S).group(1)
    camp = campaign_from_data(tomllib.loads(example))
    assert camp.size == 3 * 6 * 100 and camp.sample(0).scenario.scenario.duration == 20.0
    rob = load_campaign("robustness")
    assert list(rob.controllers) == list(REGISTRY)  # every controller
    assert rob.n_points == 12 and rob.samples == 100 and rob.size == len(REGISTRY) * 12 * 100
    assert {p: [lab for lab, _ in v] for p, v in rob.axes} == {
        "wind.intensity": ["light", "moderate", "severe"], "vehicle.preset": ["ideal", "paper-limited"],
        "sensors": ["off", "on"]}
    lim = rob.sample(rob.index(0, 3, 0)).scenario  # light, paper-limited, sensors on
    v = lim.build_vehicle()  # the whole preset: l once and real motors, not paper's l-twice moments
    assert v.moment_model == "physical" and v.actuators.force_max is not None and v.actuators.time_constant == 0.05
    assert lim.sensors is not None and lim.wind.turbulence == "dryden"
    masses = [rob.sample(k).scenario.vehicle.m for k in range(200)]
    assert 0.2385 <= min(masses) and max(masses) <= 0.2915


def test_base_path_is_relative_to_the_campaign_file(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "hover.toml").write_text(
        '[scenario]\nduration = 0.2\n[reference]\nkind = "hover"\nposition = [1.0, 2.0, -3.0]\n')
    (tmp_path / "sub" / "c.toml").write_text(
        '[campaign]\nname = "h"\nbase = "hover.toml"\ncontrollers = ["pid"]\nsamples = 2\n')
    camp = load_campaign(tmp_path / "sub" / "c.toml")
    assert camp.size == 2 and list(camp.base.reference.position) == [1.0, 2.0, -3.0]
    assert camp.sample(1).scenario.scenario.duration == 0.2


def test_a_store_killed_while_being_created_is_started_afresh(small, tmp_path):
    import sqlite3

    out = tmp_path / "c"
    out.mkdir()
    sqlite3.connect(out / "campaign.sqlite").close()  # the file exists, the creating transaction never committed
    res = run_campaign(small, out, workers=1, chunk=24)
    assert res.complete and res.flown == 24

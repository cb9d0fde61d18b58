"""Parameter sweeps (issue 8): spec validation, executors, failures, resume, CLI."""

from __future__ import annotations

import concurrent.futures as cf
import concurrent.futures.process  # noqa: F401 - cf.process.BrokenProcessPool below
import csv
import json
import logging
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

import ttcaf_pin
from ttcaf_pin.cli import main
from ttcaf_pin.exceptions import ScenarioError
from ttcaf_pin.scenario import paper_scenario
from ttcaf_pin.sweep import (
    TIMING_METRICS,
    SweepSpec,
    run_sweep,
    run_variant,
    variant_hash,
)

SHORT = 0.5  # s of simulated time per variant: what is compared needs no length

GOOD = f"""\
base = "paper"
[set]
duration = {SHORT}
[axes]
"environment.stiffness" = [86.9, 173.8]
"controller.type" = ["ttcaf", "ttca"]
"""

# The middle variant is far too stiff for one plant step per control period:
# it fails at run time (UnstableStep), after validation.
WITH_BAD = f"""\
base = "paper"
mode = "zip"
[set]
duration = {SHORT}
"simulation.substeps" = 1
[axes]
"environment.stiffness" = [86.9, 1.0e7, 173.8]
"controller.type" = ["ttcaf", "ttcaf", "spr"]
"""


def _write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _strip(table) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING_METRICS} for r in table]


@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


# ------------------------------------------------------------------ the spec
def test_variants_product_zip_and_range(tmp_path):
    spec = SweepSpec.from_toml(_write(tmp_path, GOOD))
    vs = spec.variants()
    assert [v.axes for v in vs] == [
        {"environment.stiffness": 86.9, "controller.type": "ttcaf"},
        {"environment.stiffness": 86.9, "controller.type": "ttca"},
        {"environment.stiffness": 173.8, "controller.type": "ttcaf"},
        {"environment.stiffness": 173.8, "controller.type": "ttca"},
    ]
    assert all(v.scenario["duration"] == SHORT for v in vs)
    assert len({v.key for v in vs}) == 4
    # another controller with another default estimator gets it, with its defaults
    assert vs[0].scenario["estimator"] == {"type": "fuzzy", "gain_ratio": 1000.0 / 86.9}
    assert vs[1].scenario["estimator"] == {}
    # one with the base's estimator keeps the base's settings (the paper's gain)
    fb = SweepSpec.from_dict({"base": "paper", "axes": {"controller.type": ["ttcaf-fb"]}})
    assert fb.variants()[0].scenario["estimator"] == vs[0].scenario["estimator"]
    # the key is the hash of the canonical scenario dict
    assert vs[0].key == variant_hash(vs[0].scenario)

    spec = SweepSpec.from_dict(
        {
            "base": "paper",
            "mode": "zip",
            "axes": {
                "simulation.seed": {"range": [3, 6]},
                "task.force.offset": {"linspace": [0.3, 0.5, 3]},
            },
        }
    )
    vs = spec.variants()
    assert [v.axes["simulation.seed"] for v in vs] == [3, 4, 5]
    assert [v.axes["task.force.offset"] for v in vs] == pytest.approx([0.3, 0.4, 0.5])
    # unquoted dotted TOML keys (nested tables) mean the same as quoted ones
    spec = SweepSpec.from_toml(
        _write(tmp_path, 'base = "paper"\n[axes]\nenvironment.stiffness = [1.0, 2.0]\n', "n.toml")
    )
    assert list(spec.axes) == ["environment.stiffness"]


def test_relative_base_file_and_its_errors(tmp_path):
    (tmp_path / "sub").mkdir()
    wall = paper_scenario().replace(duration=SHORT, name="wall")
    (tmp_path / "sub" / "wall.toml").write_text(wall.to_toml(), encoding="utf-8")
    sw = _write(tmp_path / "sub", 'base = "wall.toml"\n[axes]\n"task.period" = [10.0, 20.0]\n')
    vs = SweepSpec.from_toml(sw).variants()
    assert [v.scenario["name"] for v in vs] == ["wall", "wall"]
    assert vs[1].scenario["task"]["period"] == 20.0
    # an error in the base scenario names the base file
    (tmp_path / "sub" / "wall.toml").write_text(wall.to_toml().replace("period", "perod"))
    with pytest.raises(ScenarioError, match=r"wall\.toml"):
        SweepSpec.from_toml(sw).variants()
    with pytest.raises(ScenarioError, match="scenario file not found"):
        SweepSpec.from_dict({"base": "nope.toml", "axes": {"duration": [1.0]}}).variants()


@pytest.mark.parametrize(
    "text, key",
    [
        ('base = "paper"\n[axes]\n"controler.type" = ["ttc"]\n', "controler"),
        ('base = "paper"\n[axes]\n"environment.stiffnes" = [1.0]\n', "environment.stiffnes"),
        ('base = "paper"\n[axes]\n"environment.stiffness" = [1.0, -5.0]\n', "-5.0"),
        ('base = "paper"\n[axes]\n"controller.type" = ["ttcaf", "tcc"]\n', "controller.type"),
        ('base = "paper"\n[axes]\n"duration.x" = [1.0]\n', "duration.x"),
        ('base = "paper"\n[axes]\n"duration" = []\n', "axes.duration"),
        ('base = "paper"\n[axes]\n"duration" = 3.0\n', "axes.duration"),
        ('base = "paper"\n[axes]\n"simulation.seed" = { range = [0.5, 2] }\n', "simulation.seed"),
        ('base = "paper"\naxis = 1\n[axes]\n"duration" = [1.0]\n', "axis"),
        ('base = "paper"\nmode = "grid"\n[axes]\n"duration" = [1.0]\n', "mode"),
        ('[axes]\n"duration" = [1.0]\n', "base"),
        ('base = "paper"\n', "axes"),
        ('base = "paper"\n[set]\nduration = 1.0\n[axes]\nduration = [2.0]\n', "duration"),
        (
            'base = "paper"\nmode = "zip"\n[axes]\nduration = [1.0, 2.0]\n'
            '"controller.type" = ["ttc"]\n',
            "axes",
        ),
        ('base = "paper"\n[axes\n', ""),  # invalid TOML
    ],
)
def test_bad_sweep_fails_before_anything_runs(tmp_path, text, key):
    sw = _write(tmp_path, text)
    out = tmp_path / "out"
    with pytest.raises(ScenarioError) as info:
        run_sweep(sw, "serial", out=out)
    msg = str(info.value)
    assert key in msg and str(sw) in msg, msg
    assert not out.exists()  # nothing ran, nothing written
    # the CLI: exit 2, one "error:" line naming the key and the file
    assert main(["sweep", str(sw), "--out", str(out), "--quiet"]) == 2
    assert not out.exists()


def test_cli_exit_codes(tmp_path, capsys, monkeypatch):
    assert main(["sweep", str(tmp_path / "missing.toml"), "--quiet"]) == 2
    assert "sweep file not found" in capsys.readouterr().err
    sw = _write(tmp_path, GOOD)
    assert main(["sweep", str(sw), "--workers", "0", "--quiet"]) == 2
    assert "--workers" in capsys.readouterr().err
    (tmp_path / "afile").write_text("x")
    assert main(["sweep", str(sw), "--out", str(tmp_path / "afile"), "--quiet"]) == 2
    # --scheduler without dask installed: exit 2 naming the extra
    monkeypatch.setitem(sys.modules, "distributed", None)
    assert main(["sweep", str(sw), "--scheduler", "local", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "ttcaf-pin[dask]" in err and "Traceback" not in err


def test_seeds_derived_per_variant_when_noisy():
    base = {"base": "paper", "set": {"simulation.q_noise": 1e-4}}
    spec = SweepSpec.from_dict({**base, "axes": {"environment.stiffness": [80.0, 90.0]}})
    a, b = spec.variants(), spec.variants()
    seeds = [v.scenario["simulation"]["seed"] for v in a]
    assert seeds == [v.scenario["simulation"]["seed"] for v in b]  # reproducible
    assert seeds[0] != seeds[1] and all(v.seed == s for v, s in zip(a, seeds))
    # an explicit seed (set or axis) is kept; no noise: no seed added
    spec = SweepSpec.from_dict(
        {
            "base": "paper",
            "set": {"simulation.q_noise": 1e-4, "simulation.seed": 7},
            "axes": {"environment.stiffness": [80.0, 90.0]},
        }
    )
    assert [v.scenario["simulation"]["seed"] for v in spec.variants()] == [7, 7]
    spec = SweepSpec.from_dict({"base": "paper", "axes": {"environment.stiffness": [80.0]}})
    assert "seed" not in spec.variants()[0].scenario.get("simulation", {})


# ------------------------------------------------------------------ running
def test_same_metrics_serial_process_dask(tmp_path, dask_client):
    sw = _write(tmp_path, GOOD)
    serial = run_sweep(sw, "serial")
    process = run_sweep(sw, "process", workers=2)
    dask = run_sweep(sw, dask_client)  # a distributed.Client: its get_executor()
    dask_addr = run_sweep(sw, "dask", scheduler=dask_client.scheduler.address)
    assert serial.stats["ran"] == 4 and serial.stats["failed"] == 0
    assert all(r["error"] is None for r in serial)
    assert _strip(process) == _strip(serial)
    assert _strip(dask) == _strip(serial)
    assert _strip(dask_addr) == _strip(serial)
    assert process.stats["executor"] == "process pool (2 workers)"
    assert dask_addr.stats["executor"].startswith("dask tcp://")
    assert serial[1]["controller"] == "ttca" and serial[1]["estimator"] == "sensor"


def test_failing_variant_is_recorded_and_resume_skips_done(tmp_path):
    sw = _write(tmp_path, WITH_BAD)
    out = tmp_path / "out"
    table = run_sweep(sw, "process", workers=2, out=out)
    timing = {"wall_time_s": 0, "task_elapsed_s": 0, "task_cpu_s": 0}
    assert table.stats | timing == {
        "variants": 3, "unique": 3, "cached": 0, "ran": 3, "ok": 2, "failed": 1,
        "executor": "process pool (2 workers)", **timing,
    }  # fmt: skip
    assert 0 < table.stats["task_cpu_s"] and 0 < table.stats["task_elapsed_s"]
    with open(out / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    header = list(rows[0])
    assert header[:2] == ["environment.stiffness", "controller.type"]
    assert header[-2:] == ["error", "variant"]
    assert "force_error_peak_pct" in header and "window" not in header  # scalars only
    assert [r["error"] == "" for r in rows] == [True, False, True]
    assert rows[1]["error"].startswith("UnstableStep: ") and rows[1]["force_error_peak_pct"] == ""
    assert float(rows[2]["force_error_peak_pct"]) > 0 and rows[2]["controller"] == "spr"
    md = (out / "sweep.md").read_text()
    assert "2 ok, 1 failed" in md and "UnstableStep" in md
    assert (out / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    files = sorted((out / "variants").glob("*.json"))
    assert [f.stem for f in files] == sorted(r["variant"] for r in rows)
    rec = json.loads(files[0].read_text())
    assert {"variant", "axes", "status", "metrics", "error", "scenario"} <= set(rec)
    mtimes = {f: f.stat().st_mtime_ns for f in files}

    # rerun: nothing simulated (the failure is deterministic: kept too), same table
    again = run_sweep(sw, "process", workers=2, out=out)
    assert again.stats["ran"] == 0 and again.stats["cached"] == 3
    assert again.stats["executor"] == "none (nothing to run)"
    assert {f: f.stat().st_mtime_ns for f in files} == mtimes
    assert _strip(again) == _strip(table)

    # a grown sweep runs only the new variant; a corrupt record is run again
    files[0].write_text("{not json")
    grown = sw.read_text().replace("173.8]", "173.8, 43.45]").replace('"spr"]', '"spr", "ttca"]')
    sw.write_text(grown)
    third = run_sweep(sw, "serial", out=out)
    assert third.stats["ran"] == 2 and third.stats["cached"] == 2 and len(third) == 4


class _LostWorkers(cf.Executor):
    """Every task fails outside the simulation (as when a worker dies)."""

    def submit(self, fn, /, *args, **kwargs):
        fut = cf.Future()
        fut.set_exception(cf.process.BrokenProcessPool("worker died"))
        return fut


def test_infrastructure_failures_are_reported_not_stored(tmp_path):
    sw = _write(tmp_path, GOOD)
    out = tmp_path / "out"
    table = run_sweep(sw, _LostWorkers(), out=out)
    assert table.stats["failed"] == 4 and table.stats["ran"] == 0
    assert all(r["error"] == "BrokenProcessPool: worker died" for r in table)
    assert not list((out / "variants").glob("*.json"))
    assert (out / "sweep.csv").is_file()


def test_run_variant_never_raises():
    d = paper_scenario(duration=0.2, **{"simulation.max_speed": 1e-9}).to_dict()
    rec = run_variant(d)
    assert rec["status"] == "error" and rec["error"].startswith("SimulationDiverged: ")
    ok = run_variant(paper_scenario(duration=0.2).to_dict())
    assert ok["status"] == "ok" and ok["metrics"]["duration"] == 0.2


def test_as_frame(tmp_path):
    pytest.importorskip("pandas")
    df = run_sweep(
        {"base": "paper", "set": {"duration": 0.2}, "axes": {"environment.stiffness": [80.0]}},
        "serial",
        as_frame=True,
    )
    assert list(df.columns[:1]) == ["environment.stiffness"] and df.attrs["stats"]["ran"] == 1


def test_cli_sweep_writes_outputs(tmp_path, capsys):
    sw = _write(tmp_path, WITH_BAD)
    out = tmp_path / "out"
    assert main(["sweep", str(sw), "--workers", "2", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "| environment.stiffness | controller.type |" in cap.out
    assert "1 of 3 variants failed" in cap.err
    for name in ("sweep.csv", "sweep.md", "sweep.png"):
        assert (out / name).is_file()


def _dask_cli():
    exe = Path(sys.executable).with_name("dask")
    return str(exe) if exe.is_file() else shutil.which("dask")


@pytest.mark.slow
@pytest.mark.skipif(_dask_cli() is None, reason="the dask command line is not installed")
def test_separately_started_scheduler(tmp_path):
    pytest.importorskip("distributed")
    dask = _dask_cli()
    sched_file = tmp_path / "scheduler.json"
    env = dict(os.environ)
    root = str(Path(ttcaf_pin.__file__).resolve().parent.parent)
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    common = dict(env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path)
    procs = [
        subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                          "--no-dashboard", "--scheduler-file", str(sched_file)], **common)
    ]  # fmt: skip
    try:
        deadline = time.monotonic() + 30
        while not sched_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert sched_file.is_file(), "dask scheduler did not start"
        time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        procs.append(
            subprocess.Popen([dask, "worker", "--scheduler-file", str(sched_file), "--nworkers",
                              "2", "--nthreads", "1", "--no-dashboard"], **common)
        )  # fmt: skip
        sw = _write(tmp_path, GOOD)
        out = tmp_path / "out"
        assert main(["sweep", str(sw), "--scheduler", address, "--out", str(out), "--quiet"]) == 0
        with open(out / "sweep.csv", newline="") as fh:
            rows = list(csv.DictReader(fh))
        assert len(rows) == 4 and all(r["error"] == "" for r in rows)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()


_SCRIPT = """\
from ttcaf_pin.sweep import run_sweep

spec = {"base": "paper", "set": {"duration": 0.02}, "axes": {"environment.stiffness": [80.0]}}
@BODY@
"""


@pytest.mark.parametrize(
    "body,refused",
    [
        ("table = run_sweep(spec, 'process', workers=1)", True),
        ("def main():\n    run_sweep(spec, workers=1)\n\nmain()", True),
        (
            "if __name__ == '__main__':\n    print('ok', run_sweep(spec, workers=1).stats['ok'])",
            False,
        ),
    ],
)
def test_unguarded_script_is_refused_before_workers_start(tmp_path, body, refused):
    """A script calling the sweep at its top level without the __main__ guard used to
    fail every variant with BrokenProcessPool and exit 0 (issue 26): the workers import
    the script again when they start. It is refused first, naming the script and the fix."""
    script = tmp_path / "study.py"
    script.write_text(_SCRIPT.replace("@BODY@", body), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    p = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=300
    )
    if refused:
        assert p.returncode != 0
        assert "BrokenProcessPool" not in p.stderr.replace("(BrokenProcessPool)", "")
        assert 'without `if __name__ == "__main__":`' in p.stderr
        assert str(script) in p.stderr
    else:
        assert p.returncode == 0, p.stderr
        assert "ok 1" in p.stdout


def test_worker_reimporting_the_script_is_named(monkeypatch):
    import multiprocessing as mp

    from ttcaf_pin.exceptions import ConfigurationError

    monkeypatch.setattr(mp.current_process(), "_inheriting", True, raising=False)
    with pytest.raises(ConfigurationError, match="__main__"):
        run_sweep({"base": "paper", "axes": {"environment.stiffness": [80.0]}}, "process")

"""The sweep engine: a Dask cluster equals serial, resumes from its cache, survives a lost
worker; the table and report read back with pandas/pyarrow (issue 22)."""

from __future__ import annotations

import os
import signal

import pandas as pd
import pyarrow.parquet as pq
import pytest
from sweep_support import grid_2x2x2, write_maneuvers, write_spec

from tirebench_bringup.sweep import engine, load_sweep
from tirebench_bringup.sweep.cli import main as sweep_main
from tirebench_bringup.sweep.results import table
from tirebench_bringup.sweep.rows import metric_columns
from tirebench_bringup.sweep.spec import load_spec

VOLATILE = ["elapsed_s", "cached"]


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster of 2 worker processes on 127.0.0.1 (one for the module: it takes seconds)."""
    from distributed import Client

    cluster = engine.local_cluster(workers=2)
    client = Client(cluster)
    yield cluster, client
    client.close()
    cluster.close()


@pytest.fixture(scope="module")
def spec_dir(tmp_path_factory):
    directory = tmp_path_factory.mktemp("sweep_engine")
    write_maneuvers(directory)
    return directory


@pytest.fixture(scope="module")
def serial(spec_dir, tmp_path_factory):
    spec = load_spec(write_spec(spec_dir, grid_2x2x2()))
    out = tmp_path_factory.mktemp("serial")
    outcome = engine.run_sweep(spec, out, serial=True)
    return spec, out, outcome


def frame_of(outcome, spec):
    return table(outcome.rows, spec).drop(columns=["elapsed_s"])


def test_serial_sweep_ran_every_run(serial):
    spec, _, outcome = serial
    assert outcome.computed == 8 and outcome.cached == 0 and outcome.failed == 0
    frame = frame_of(outcome, spec)
    assert list(frame["run"]) == list(range(8)) and frame["run_key"].is_unique
    assert (frame["status"] == "ok").all() and frame["verdict_valid"].all()
    assert frame[list(metric_columns())].notna().all().all()


def test_a_local_cluster_of_two_workers_equals_serial_value_for_value(serial, cluster, tmp_path):
    spec, _, expected = serial
    local, _ = cluster
    outcome = engine.run_sweep(spec, tmp_path, scheduler=local.scheduler_address)
    assert outcome.computed == 8 and outcome.where.startswith("scheduler tcp://127.0.0.1")
    pd.testing.assert_frame_equal(
        frame_of(outcome, spec), frame_of(expected, spec), check_exact=True
    )


def test_a_second_invocation_runs_nothing_and_one_changed_value_runs_only_its_runs(
    serial, spec_dir, tmp_path, monkeypatch
):
    import shutil

    spec, out, expected = serial
    shutil.copytree(out, tmp_path / "out")
    executed = []
    real = engine.execute

    def counting(run, *args, **kwargs):
        executed.append(run)
        return real(run, *args, **kwargs)

    monkeypatch.setattr(engine, "execute", counting)
    again = engine.run_sweep(spec, tmp_path / "out", serial=True)
    assert executed == [] and again.computed == 0 and again.cached == 8
    pd.testing.assert_frame_equal(frame_of(again, spec), frame_of(expected, spec), check_exact=True)

    changed = load_spec(
        write_spec(spec_dir, grid_2x2x2(second_friction="burckhardt_dry_asphalt"), "changed.yaml")
    )
    outcome = engine.run_sweep(changed, tmp_path / "out", serial=True)
    assert outcome.computed == 4 and outcome.cached == 4
    assert {r.values["plant_friction"] for r in executed} == {"burckhardt_dry_asphalt"}
    frame = frame_of(outcome, changed)
    kept = frame[frame["plant_friction"] == "cdw1999"].drop(
        columns=["run", "cached"], errors="ignore"
    )
    before = frame_of(expected, spec)
    before = before[before["plant_friction"] == "cdw1999"].drop(columns=["run"])
    pd.testing.assert_frame_equal(
        kept.reset_index(drop=True), before.reset_index(drop=True), check_exact=True
    )


def test_a_worker_killed_mid_sweep_loses_nothing(serial, spec_dir, cluster, tmp_path):
    """Once the first run has finished, a worker busy with another is SIGKILLed."""
    from distributed import wait

    local, client = cluster
    spec, _, expected = serial
    killed = {}

    def kill_a_busy_worker(client, futures):
        wait(futures, return_when="FIRST_COMPLETED")
        busy = [w for w, keys in client.processing().items() if keys]
        assert busy, "no worker was running a task: the kill would not be mid-sweep"
        pids = client.run(os.getpid, workers=[busy[0]])
        killed.update(pids)
        os.kill(pids[busy[0]], signal.SIGKILL)

    outcome = engine.run_sweep(
        spec, tmp_path / "cluster", client=client, on_submitted=kill_a_busy_worker
    )
    assert killed
    frame = frame_of(outcome, spec)
    assert len(frame) == 8 and frame["run_key"].is_unique and (frame["status"] == "ok").all()
    assert outcome.computed == 8 and len(set(outcome.keys_computed)) == 8
    pd.testing.assert_frame_equal(frame, frame_of(expected, spec), check_exact=True)
    assert len(list((tmp_path / "cluster" / "cache").glob("*.json"))) == 8


def test_the_command_writes_a_table_pyarrow_and_pandas_read_and_a_report(spec_dir, tmp_path):
    data = {
        "fixed": {"maneuver_set": "maneuvers.yaml", "maneuver": "short_ramp"},
        "grid": {"plant_friction": ["cdw1999", "cdw2003"]},
        "runs": [{"maneuver": "too_fast"}],
        "metrics": ["slip_velocity_error_rms"],  # one figure per swept axis: the test stays short
    }
    data["keep_series"] = True
    path = write_spec(spec_dir, data, "cli.yaml")
    out = tmp_path / "out"
    assert sweep_main([str(path), "--out", str(out), "--serial", "--quiet"]) == 0
    arrow = pq.read_table(out / "results.parquet")
    assert arrow.num_rows == 3
    frame = load_sweep(out)
    csv = pd.read_csv(out / "results.csv")
    assert list(csv.columns) == list(frame.columns)
    assert list(csv["slip_velocity_error_rms"].fillna(-1)) == list(
        frame["slip_velocity_error_rms"].fillna(-1)
    )
    infeasible = frame[frame["maneuver"] == "too_fast"].iloc[0]
    assert infeasible["status"] == "infeasible" and "infeasible" in infeasible["reason"]
    assert pd.isna(infeasible["slip_velocity_error_rms"])
    text = (out / "report.md").read_text()
    assert "too_fast" not in text or "n/a (infeasible)" in text
    assert "not energy-conserving" in text and "![" in text
    assert any((out / "figures").glob("*_vs_plant_friction.png"))
    from tirebench_bringup.sweep import load_series

    series = load_series(out, frame.loc[0, "run_key"])
    assert len(series) == frame.loc[0, "steps"]

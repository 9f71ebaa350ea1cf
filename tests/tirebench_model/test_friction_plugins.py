"""Friction plugins (issue 27): a new model is its file and its registration, nothing else.

Two models under ``plugins/`` register themselves at import — a sixth static map
(Kiencke's μ(λ)) and a dynamic model with an internal state (a Magic Formula
relaxed over a relaxation length) — and touch no product file.  Each runs in
a process of its own (``plugins/plugin_run.py``), so its registration stays
out of this session's registry; there the bench takes it through every place
that asks the registry what a model can do: the loader, the perturbed bench,
the plant's integrator, a closed loop with the backstepping controller, the
friction-state observer and identification's replay.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tirebench_model.friction import registry

RUNNER = Path(__file__).parent / "plugins" / "plugin_run.py"
PLUGINS = ("kiencke_map", "relaxed_magic_formula")


@pytest.fixture(scope="module", params=PLUGINS)
def report(request: pytest.FixtureRequest) -> dict:
    child = subprocess.run(
        [sys.executable, str(RUNNER), request.param],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert child.returncode == 0, child.stderr[-3000:]
    return json.loads(child.stdout)


def test_the_plugin_is_registered_there_and_not_here(report: dict) -> None:
    assert report["registered"]
    assert report["model"] not in registry.model_names()  # this session's registry: shipped only
    assert report["round_trip"]  # the loader takes a set with the plugin and gives it back


def test_a_perturbed_bench_scales_the_keys_the_plugin_declares(report: dict) -> None:
    perturbation = report["perturbation"]
    declared = perturbation["declared"]
    assert declared and set(declared) <= set(report["record_fields"])
    for name, ratio in perturbation["ratios"].items():
        if name in declared:
            assert ratio != 1.0 and 0.7 < ratio < 1.4, name  # one draw of exp(0.05·n)
            assert f"friction.{name} " in perturbation["description"], name
        else:
            assert ratio == 1.0, name


def test_the_plugin_runs_a_closed_loop(report: dict) -> None:
    loop = report["closed_loop"]
    assert loop["plant_friction"] == report["model"]
    assert loop["samples"] == 401 and loop["finite"]
    # The backstepping controller on the plugin's map takes out the start's slip error.
    assert loop["slip_error_start"] == pytest.approx(0.05)
    assert loop["slip_error_end"] < 0.01 * loop["slip_error_start"]
    assert loop["friction_span"] > 0.0  # the plant's μ moved with the slip


def test_the_integrator_resolves_the_state_the_model_describes(report: dict) -> None:
    integration = report["integration"]
    if report["model"] not in report["dynamic_models"]:
        assert integration["state_size"] == 0 and integration["relaxation"] is None
        return
    assert integration["state_size"] == 1
    relaxation = integration["relaxation"]
    assert relaxation > integration["electrical_rate"]  # the plugin's own rate is the fastest
    assert integration["fastest_rate"] == relaxation
    # θ = 0.25: at least 1 ms · R1|ω1|/L_r / θ sub-steps per period.
    assert integration["substeps_per_period"] >= 1e-3 * relaxation / 0.25


def test_the_observer_and_the_replay_ask_for_a_bristle_state(report: dict) -> None:
    """Neither plugin is a LuGre model: the observer refuses both, naming the models it takes;
    the replay gives a static map's μ as its map and refuses a state it cannot replay."""
    assert "dynamic LuGre" in report["observer_error"]
    assert report["model"] in report["observer_error"]
    assert "lugre_distributed" in report["observer_error"]
    replay = report["replay"]
    if report["model"] in report["dynamic_models"]:
        assert not replay["replayed"] and "no replay" in replay["error"]
    else:
        assert replay["replayed"] and replay["equals_steady_map"]

"""The README's identification section runs as written (issue 20), on a short set of procedures.

The first ``sh`` block of README.md's "Identification and calibration" section is
read, its commands are run in order through the ``tirebench`` dispatcher, in a
temporary directory, with two changes that keep the test short and say so:
``simulate-procedures`` simulates only the procedures the later commands need
(the three calibration runs, the slip steps, one traction sweep and the slip
oscillation), and
``compare`` is given the bags that exist, two models (the simulating one and a
static map) instead of five.  What is checked is the workflow's result against
the simulated truth (``truth.yaml``, which the bags do not carry), and
``compare``'s verdict on noisy data.
"""

from __future__ import annotations

import os
import re
import shlex
from pathlib import Path

import pytest

from tirebench_bringup import cli
from tirebench_model.parameters import load_parameter_set

README = Path(__file__).resolve().parents[2] / "README.md"
SHORT = ["locked_rotor", "free_spin", "coast_down", "slip_steps_and_reversals"]
TRAINING = ["sweep_traction_from_8", "slip_steps_and_reversals"]
HOLDOUT = "slip_oscillation_from_8"  # hysteresis: where a static map is clearly worse


def readme_commands() -> list[list[str]]:
    text = README.read_text(encoding="utf-8")
    section = text.split("## Identification and calibration", 1)[1]
    block = re.search(r"```sh\n(.*?)```", section, re.S)
    assert block, "no sh block in the README's identification section"
    joined = block.group(1).replace("\\\n", " ")
    commands = []
    for line in joined.splitlines():
        words = shlex.split(line, comments=True)
        if words:
            assert words[0] == "tirebench", line
            commands.append(words[1:])
    return commands


def test_the_readme_identification_commands_run(tmp_path, capsys, monkeypatch) -> None:
    commands = readme_commands()
    assert [c[0] for c in commands] == ["simulate-procedures", "calibrate", "fit", "compare"]
    monkeypatch.chdir(tmp_path)
    for words in commands:
        if words[0] == "simulate-procedures":
            words = [*words, "--procedures", *SHORT, TRAINING[0], HOLDOUT]
        if words[0] == "compare":
            words = [
                "compare",
                *(f"study/{name}" for name in TRAINING),
                "--holdout",
                f"study/{HOLDOUT}",
                *words[words.index("--params") :],
                "--models",
                "lugre_distributed,burckhardt",
            ]
        code = cli.main(words)
        captured = capsys.readouterr()
        assert code == 0, f"tirebench {' '.join(words)}: {captured.err[-2000:]}"
    truth = load_parameter_set("study/truth.yaml")
    calibrated = load_parameter_set("study/calibrated.yaml")
    for name in ("armature_resistance", "torque_constant", "roller_inertia"):
        assert getattr(calibrated, name) == pytest.approx(getattr(truth, name), rel=0.02), name
    fitted = load_parameter_set("study/fitted.yaml")
    assert fitted.friction.values.bristle_stiffness == pytest.approx(
        truth.friction.values.bristle_stiffness, rel=0.05
    )
    table = captured.out
    row = {
        line.split("|")[1].strip(): line.split("|")[-2].strip()
        for line in table.splitlines()
        if line.startswith("| lugre_distributed") or line.startswith("| burckhardt")
    }
    assert row["lugre_distributed"] == "yes / yes / yes", table
    assert row["burckhardt"].endswith("/ no"), table  # a static map on the transients
    assert os.path.isfile("study/report/report.md")

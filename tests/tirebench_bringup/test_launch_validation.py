"""A launch judged before anything starts (issue 29): one line, exit 2, nothing started, no bag.

Each bad value is given to ``tirebench launch`` in this process with the launch's
machinery replaced by one that fails the test if it is ever built: an exit status
2 from there means the value was refused before any domain was claimed or any
process started.  The run and record directories given are checked not to exist
afterwards.  What the nodes themselves say of the same values (they declare from
the same tables) is the node tests' (tests/tirebench_node/test_node_parameter_services.py).
"""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from tirebench_bringup import launch_sequence
from tirebench_bringup.cli import main as tirebench
from tirebench_bringup.launch_errors import LaunchError
from tirebench_bringup.launch_validation import validate_launch
from tirebench_bringup.launcher import build_parser, config_from_args

NODES = ("plant", "trajectory", "controller", "recorder", "live_view")
#: What makes each node part of the launch (the recorder and live view are optional).
STARTS = {"recorder": ["--record", "{bag}"], "live_view": ["--live", "0"]}


class NothingStarts:
    """Stands for the launch's machinery: building it at all fails the test."""

    def __init__(self, *_args: object, **_kwargs: object) -> None:
        raise AssertionError("the launch went on to start: the value was not refused before")


def refused(tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch, *args: str) -> str:
    """The one stderr line of a launch refused before anything starts (exit 2)."""
    monkeypatch.setattr(launch_sequence, "Launch", NothingStarts)
    run_dir, bag = tmp_path / "run", tmp_path / "bag"
    argv = [a.format(bag=bag) for a in args]
    code = tirebench(["launch", *argv, "--run-dir", str(run_dir)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert not run_dir.exists() and not bag.exists()
    return lines[0]


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (
            ["--set", "plant.command_timeout:=nan"],
            "'command_timeout' (t_out) = nan is outside its allowed range: a number in (0, 60] s",
        ),
        (["--set", "plant.command_timeout:=-1"], "'command_timeout' (t_out) = -1.0"),
        (["--set", "plant.command_timeout:=1e308"], "'command_timeout' (t_out) = 1e+308"),
        (
            ["--set", "controller.gains.slip_gain:=nan"],
            "'slip_gain' (f) = nan is outside its allowed range: a finite number in (0, 1e+06] 1/s",
        ),
        (["--set", "controller.gains.current_gain:=-5.0"], "'current_gain' (β) = -5.0"),
        (["--set", "controller.gains.slip_gain:=1e308"], "'slip_gain' (f) = 1e+308"),
        (["--set", "plant.sensor_current_noise:=nan"], "'sensor_current_noise' (σ_i) = nan"),
        (["--set", "plant.sensor_encoder_counts:=-3"], "'sensor_encoder_counts' (N_enc) = -3"),
        (["--set", "plant.sensor_friction_noise:=1e308"], "'sensor_friction_noise'"),
        (["--period", "nan"], "--period nan: 'control_period' (T) = nan"),
        (["--period", "-0.001"], "--period -0.001: 'control_period' (T) = -0.001"),
        (["--period", "1e9"], "--period 1000000000.0: 'control_period' (T)"),
        (["--timeout", "nan"], "--timeout nan: must be a number in (0, 1e+06] s"),
        (["--timeout", "-5"], "--timeout -5.0: must be a number in (0, 1e+06] s"),
        (["--set", "controller.reference_wait:=.inf"], "'reference_wait' (t_ref) = inf"),
        (["--set", "trajectory.lookahead_steps:=-1"], "'lookahead_steps' (n_ahead) = -1"),
        (
            ["--set", "plant.mode:=fast"],
            "'mode' = 'fast' is not one of the allowed values: lockstep, realtime",
        ),
        (["--set", "plant.rt_priority:=5"], "real-time priority 5 needs policy fifo or rr"),
        (["--maneuver", "no_such_maneuver"], "maneuver set 'bench' has no maneuver"),
        (
            ["--record", "{bag}", "--set", "recorder.chunk_size:=0"],
            "'chunk_size' (chunk_size) = 0",
        ),
        (["--live", "0", "--set", "live_view.port:=70000"], "'port' (port) = 70000"),
        (["--set", "recorder.chunk_size:=5"], "no recorder node runs in this launch"),
        (
            ["--plant", "driver", "--set", "plant.link_timeout:=nan"],
            "'link_timeout' (t_link) = nan",
        ),
    ],
)
def test_a_bad_value_is_refused_before_anything_starts(tmp_path, capsys, monkeypatch, args, named):
    line = refused(tmp_path, capsys, monkeypatch, *args)
    assert line.startswith("tirebench launch: ") and named in line, line
    given = next((a for a in args if ":=" in a), None)
    if given is not None:
        assert f"--set {given}" in line, line  # the key is named as it was given


@pytest.mark.parametrize("node", NODES)
def test_a_lifeline_timeout_of_1e9_is_refused_for_every_node(tmp_path, capsys, monkeypatch, node):
    """The range ≤ 1.5 s keeps "every node gone within 2 s" whatever a file or --set says."""
    line = refused(
        tmp_path,
        capsys,
        monkeypatch,
        *STARTS.get(node, []),
        "--set",
        f"{node}.lifeline_timeout:=1e9",
    )
    assert (
        f"--set {node}.lifeline_timeout:=1e9: 'lifeline_timeout' (t_life) = 1000000000.0 is "
        "outside its allowed range: a number in (0, 1.5] s"
    ) in line, line


def test_a_misspelt_name_is_answered_with_the_nodes_own_parameter(tmp_path, capsys, monkeypatch):
    line = refused(tmp_path, capsys, monkeypatch, "--set", "plant.tyre_speed_limit:=100")
    assert "unknown parameter 'tyre_speed_limit' of plant; did you mean 'tire_speed_limit'?" in line
    allowed = line.split("(allowed: ", 1)[1]
    # The node's own parameters, then the bench set's keys.
    for own in ("command_timeout", "tire_speed_limit", "lifeline_timeout", "autostart"):
        assert own in allowed.split(", and the bench set's keys")[0], line
    assert "tire_speed_rating" in allowed.split(", and the bench set's keys")[1], line
    line = refused(tmp_path, capsys, monkeypatch, "--set", "controller.gains.slp_gain:=3")
    assert "unknown gain 'slp_gain'" in line and "slip_gain" in line, line


def test_a_bag_of_an_earlier_run_is_never_written_into(tmp_path, capsys, monkeypatch):
    earlier = tmp_path / "bag"
    earlier.mkdir()
    (earlier / "metadata.yaml").write_text("an earlier run's bag\n")
    monkeypatch.setattr(launch_sequence, "Launch", NothingStarts)
    assert tirebench(["launch", "--record", str(earlier)]) == 2
    line = capsys.readouterr().err.strip()
    assert f"--record {str(earlier)!r}: already exists and is not empty" in line, line
    assert (earlier / "metadata.yaml").read_text() == "an earlier run's bag\n"


class FailsBeforeItsFirstStep:
    """A launch that gets as far as the recorder opening its bag, then fails (a node dies)."""

    said: list[str] = []

    def __init__(self, config, out) -> None:
        self.config = config
        self.out = out
        self.started_run = False
        self.run_dir = Path(config.run_dir)

    def say(self, message: str) -> None:
        self.said.append(message)

    def prepare_environment(self) -> None:
        bag = Path(self.config.record)
        bag.mkdir(parents=True, exist_ok=True)  # as the recorder does when it starts
        (bag / "metadata.yaml").write_text("opened\n")
        (bag / "bag_0.mcap").write_bytes(b"\x89MCAP0\r\n")
        raise LaunchError("the plant died before the run started", 1, node="plant")

    def newest_step(self) -> None:
        return None

    def stop(self) -> dict[str, int]:
        return {}


@pytest.mark.parametrize("existed", [False, True])
def test_a_launch_that_fails_before_its_first_step_leaves_no_bag(tmp_path, monkeypatch, existed):
    bag = tmp_path / "bag"
    if existed:
        bag.mkdir()  # an empty directory the user made: kept, emptied of what the launch wrote
    FailsBeforeItsFirstStep.said = []
    monkeypatch.setattr(launch_sequence, "Launch", FailsBeforeItsFirstStep)
    config = config_from_args(
        build_parser().parse_args(
            [
                "--record",
                str(bag),
                "--run-dir",
                str(tmp_path / "run"),
                "--set",
                "plant.tire_speed_limit:=1000",
            ]
        )
    )
    assert launch_sequence.run_launch(config, io.StringIO()) == 1
    assert bag.exists() == existed and (not existed or not any(bag.iterdir()))
    said = FailsBeforeItsFirstStep.said
    assert f"no step was run: removed the unfinished bag {bag}" in said, said
    # The trip held at its rating is said by the launcher, one line, before anything started.
    assert said[0] == (
        "warning: plant: 'tire_speed_limit' = 1000 is above 'tire_speed_rating' = 250: the trip is "
        "held at the rating (250); raise 'tire_speed_rating' in the parameter set only from the "
        "data sheet"
    ), said


def test_a_good_launch_passes_with_its_warnings():
    config = config_from_args(
        build_parser().parse_args(
            ["--set", "plant.roller_speed_limit:=1e9", "--set", "plant.over_current_limit:=0"]
        )
    )
    checks = validate_launch(config)
    assert checks.record is None
    assert checks.warnings == (
        "plant: 'roller_speed_limit' = 1000000000.0 is above 'roller_speed_rating' = 80: the trip "
        "is held at the rating (80); raise 'roller_speed_rating' in the parameter set only from "
        "the data sheet",
    )

"""One flag name per concept across the tirebench subcommands (tirebench_model.cli_flags).

Every subcommand's real parser is built and parsed: the new name lands in the same
destination everywhere, the old spellings still work and say the new name on
stderr, and ``--help`` names ``tirebench <command>`` and only the new flags.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import pytest

from tirebench_bringup import analysis, launcher, recorder_node, recover
from tirebench_control import thesis_comparison
from tirebench_identification import calibrate_cli, cli_common, compare_cli, fit_cli
from tirebench_model import cli as plant_cli
from tirebench_trajectory import check_cli

# command -> (parser factory, arguments needed besides the flag under test)
PARAMS: dict[str, tuple[Callable[[], argparse.ArgumentParser], list[str], tuple[str, ...]]] = {
    "simulate": (plant_cli.build_parser, ["simulate"], ("--parameters", "-p")),
    "consistency": (plant_cli.build_parser, ["consistency"], ("--parameters", "-p")),
    "check": (check_cli._parser, ["ramp"], ()),
    "launch": (launcher.build_parser, [], ("--parameters", "--parameter-set")),
    "record": (recorder_node.build_parser, [], ("--parameter-set",)),
    "analyze": (analysis.build_parser, ["bag"], ("--parameters", "--bench")),
    "fit": (fit_cli.build_parser, ["bag", "--model", "burckhardt"], ("--bench",)),
    "calibrate": (calibrate_cli.build_parser, ["bag"], ("--bench",)),
    "compare": (compare_cli.build_parser, ["bag", "--holdout", "b"], ("--bench",)),
}
OUT: dict[str, tuple[Callable[[], argparse.ArgumentParser], list[str], tuple[str, ...]]] = {
    "record": (recorder_node.build_parser, [], ("--output",)),
    "recover": (recover.build_parser, ["bag"], ("--output",)),
    "analyze": (analysis.build_parser, ["bag"], ("--output",)),
    "thesis-comparison": (thesis_comparison.build_parser, [], ("--output",)),
    "fit": (fit_cli.build_parser, ["bag", "--model", "burckhardt"], ()),
    "calibrate": (calibrate_cli.build_parser, ["bag"], ()),
    "compare": (compare_cli.build_parser, ["bag", "--holdout", "b"], ()),
}
MANEUVER_SET = {
    "check": (check_cli._parser, ["ramp"], ("--maneuvers",)),
    "launch": (launcher.build_parser, [], ()),
}


def _cases(
    table: dict[str, tuple[Callable[[], argparse.ArgumentParser], list[str], tuple[str, ...]]],
) -> list[tuple[str, Callable[[], argparse.ArgumentParser], list[str], str | None]]:
    cases: list[tuple[str, Callable[[], argparse.ArgumentParser], list[str], str | None]] = []
    for name, (factory, rest, old) in table.items():
        cases.append((name, factory, rest, None))
        cases += [(name, factory, rest, flag) for flag in old]
    return cases


def _ids(table: dict[str, tuple[object, object, tuple[str, ...]]]) -> list[str]:
    return [
        f"{n}{'' if f is None else ' ' + f}" for n, (_, _, o) in table.items() for f in (None, *o)
    ]


@pytest.mark.parametrize(("command", "factory", "rest", "old"), _cases(PARAMS), ids=_ids(PARAMS))
def test_parameter_set_is_params_everywhere(
    command: str,
    factory: Callable[[], argparse.ArgumentParser],
    rest: list[str],
    old: str | None,
    capsys: pytest.CaptureFixture[str],
) -> None:
    args = factory().parse_args([*rest, old or "--params", "my_set.yaml"])
    assert args.params == "my_set.yaml"
    err = capsys.readouterr().err
    if old is None:
        assert "deprecated" not in err
    else:
        assert f"{old} is deprecated, use --params" in err


@pytest.mark.parametrize(("command", "factory", "rest", "old"), _cases(OUT), ids=_ids(OUT))
def test_output_is_out_everywhere(
    command: str,
    factory: Callable[[], argparse.ArgumentParser],
    rest: list[str],
    old: str | None,
    capsys: pytest.CaptureFixture[str],
) -> None:
    for flag in ("-o", old or "--out"):
        args = factory().parse_args([*rest, flag, "somewhere"])
        assert str(args.out) == "somewhere"
    err = capsys.readouterr().err
    assert ("deprecated" in err) == (old is not None)


@pytest.mark.parametrize(
    ("command", "factory", "rest", "old"), _cases(MANEUVER_SET), ids=_ids(MANEUVER_SET)
)
def test_maneuver_file_is_maneuver_set_everywhere(
    command: str,
    factory: Callable[[], argparse.ArgumentParser],
    rest: list[str],
    old: str | None,
    capsys: pytest.CaptureFixture[str],
) -> None:
    args = factory().parse_args([*rest, old or "--maneuver-set", "procedures.yaml"])
    assert args.maneuver_set == "procedures.yaml"
    assert ("--maneuver-set" in capsys.readouterr().err) == (old is not None)


def test_defaults_survive_the_hidden_aliases() -> None:
    """An alias declared after the flag must not reset its default."""
    assert launcher.build_parser().parse_args([]).params == "bench"
    assert plant_cli.build_parser().parse_args(["simulate"]).params == "bench"
    assert fit_cli.build_parser().parse_args(["b", "--model", "burckhardt"]).params is None
    assert compare_cli.build_parser().parse_args(["b", "--holdout", "c"]).out == "comparison"


@pytest.mark.parametrize(
    ("factory", "prog"),
    [
        (lambda: plant_cli.build_parser(), "tirebench"),
        (thesis_comparison.build_parser, "tirebench thesis-comparison"),
        (launcher.build_parser, "tirebench launch"),
        (analysis.build_parser, "tirebench analyze"),
    ],
)
def test_help_names_the_real_command(
    factory: Callable[[], argparse.ArgumentParser], prog: str
) -> None:
    text = factory().format_help()
    assert text.startswith(f"usage: {prog}")
    assert "tirebench-model" not in text and "compare-thesis" not in text
    for old in ("--parameters", "--parameter-set", "--bench", "--maneuvers", "--output"):
        assert old not in text  # the aliases are hidden: help shows one name per concept


def test_simulate_help_is_tirebench_simulate(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        plant_cli.build_parser().parse_args(["simulate", "--help"])
    assert capsys.readouterr().out.startswith("usage: tirebench simulate")


def test_run_names_are_file_safe_and_unique() -> None:
    names = cli_common.unique_run_names(
        ["runs/train/a/bag", "runs/train/b/bag", "runs/test/a/bag", "x/y z/run#1"],
        ["bag", "bag", "bag", "run#1"],
    )
    assert names == ["train_a_bag", "b_bag", "test_a_bag", "run_1"]
    assert cli_common.unique_run_names(["p/bag", "p/bag"], ["bag", "bag"]) == ["bag_0", "bag_1"]

"""The three commands, from bags to parameter files and the comparison report."""

from __future__ import annotations

import pytest

from tirebench_identification import calibrate_cli, compare_cli, fit_cli
from tirebench_identification.bag_export import write_run_bag
from tirebench_model.parameters import load_parameter_set


@pytest.fixture(scope="module")
def bags(distributed_runs, calibration_runs, tmp_path_factory):
    directory = tmp_path_factory.mktemp("command_bags")
    friction = {
        name: write_run_bag(run, directory / name) for name, run in distributed_runs.items()
    }
    calibration = [write_run_bag(run, directory / run.procedure) for run in calibration_runs]
    return friction, calibration


def test_fit_writes_the_fitted_bench(bags, tmp_path, capsys, true_values, nominal):
    friction, _ = bags
    out = tmp_path / "fitted.yaml"
    code = fit_cli.main(
        [
            str(friction["sweep"]),
            str(friction["steps"]),
            "--model",
            "lugre_distributed",
            "--out",
            str(out),
            "--name",
            "bench_identified",
        ]
    )
    printed = capsys.readouterr().out
    assert code == 0, printed
    fitted = load_parameter_set(out)
    assert fitted.name == "bench_identified"
    for name, value in true_values["lugre_distributed"].items():
        assert getattr(fitted.friction.values, name) == pytest.approx(value, rel=5e-3), name
    assert fitted.torque_constant == nominal.torque_constant  # only the friction is fitted
    assert "σ1" in printed and "written to" in printed


def test_calibrate_writes_the_calibrated_bench(bags, tmp_path, capsys, true_values):
    _, calibration = bags
    out = tmp_path / "calibrated.yaml"
    code = calibrate_cli.main([*map(str, calibration), "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    calibrated = load_parameter_set(out)
    for name in ("armature_resistance", "torque_constant", "roller_inertia", "load_coefficient"):
        assert getattr(calibrated, name) == pytest.approx(true_values["bench"][name], rel=1e-3), (
            name
        )
    assert out.read_text(encoding="utf-8").startswith("# Calibrated by: tirebench calibrate")


def test_compare_writes_the_report_from_bags(bags, tmp_path, capsys):
    friction, _ = bags
    out = tmp_path / "report"
    code = compare_cli.main(
        [
            str(friction["sweep"]),
            str(friction["steps"]),
            "--holdout",
            str(friction["oscillation"]),
            "--models",
            "lugre_distributed,burckhardt",
            "--out",
            str(out),
        ]
    )
    printed = capsys.readouterr().out
    assert code == 0, printed
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "| lugre_distributed |" in report and "| burckhardt |" in report
    assert "NOT SUPPORTED" in report or "SUPPORTED" in report
    assert "simulated bench" in report and "not energy-conserving" in report
    assert (out / "friction_curves.png").stat().st_size > 10_000
    for model in ("lugre_distributed", "burckhardt"):
        assert load_parameter_set(out / f"fitted_{model}.yaml").friction.model == model


def test_commands_name_bad_input(bags, tmp_path, capsys):
    friction, _ = bags
    assert fit_cli.main([str(tmp_path / "nothing"), "--model", "burckhardt"]) == 2
    assert "nothing" in capsys.readouterr().err
    assert compare_cli.main([str(friction["sweep"]), "--holdout", str(friction["sweep"])]) != 0
    assert "both fitting and validation" in capsys.readouterr().err
    assert (
        compare_cli.main(
            [str(friction["sweep"]), "--holdout", str(friction["steps"]), "--models", "coulomb"]
        )
        == 2
    )
    assert "unknown coulomb" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        fit_cli.main([str(friction["sweep"])])  # --model is required

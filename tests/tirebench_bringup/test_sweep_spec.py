"""Sweep specs: expansion; a bad spec is a one-line error naming it, before any run (issue 22)."""

from __future__ import annotations

import pytest
from sweep_support import grid_2x2x2, write_maneuvers, write_spec
from tmpfs_support import small_tmpfs

from tirebench_bringup.sweep import cli, engine
from tirebench_bringup.sweep.spec import SweepSpecError, load_spec


@pytest.fixture
def spec_dir(tmp_path):
    write_maneuvers(tmp_path)
    return tmp_path


def test_grid_expands_to_every_combination(spec_dir):
    spec = load_spec(write_spec(spec_dir, grid_2x2x2()))
    assert len(spec.runs) == 8
    combos = {
        (r.values["controller"], r.values["plant_friction"], r.values["start"]) for r in spec.runs
    }
    assert len(combos) == 8
    assert set(spec.swept) == {"controller", "plant_friction", "start"}
    assert all(
        r.values["maneuver_set"] == str((spec_dir / "maneuvers.yaml").resolve()) for r in spec.runs
    )


def test_a_gain_only_one_controller_has_is_left_out_of_the_other_and_runs_once(spec_dir):
    data = {
        "fixed": {"maneuver_set": "maneuvers.yaml", "maneuver": "short_ramp"},
        "grid": {"controller": ["backstepping", "pi"], "gains.slip_gain": [20, 80]},
        "runs": [{"controller": "pi", "gains.slip_bandwidth": 30}],
    }
    spec = load_spec(write_spec(spec_dir, data))
    # backstepping × 2 gains, pi once (slip_gain is not a PI gain), and the listed PI run
    assert len(spec.runs) == 4 and spec.duplicates == 1
    pi = [r for r in spec.runs if r.values["controller"] == "pi"]
    assert [r.gains for r in pi] == [{}, {"slip_bandwidth": 30.0}]


BAD = [
    ({"grid": {"controller": ["pi"]}, "colour": 1}, "unknown key 'colour'"),
    ({"grid": {"surface": ["ice"]}}, "unknown axis 'surface'"),
    ({"grid": {"plant_friction": ["tarmac"]}}, "unknown friction preset plant_friction = 'tarmac'"),
    ({"grid": {"controller_friction": ["tarmac"]}}, "controller_friction = 'tarmac'"),
    ({"grid": {"controller": []}}, "grid axis 'controller' is empty"),
    ({"grid": {"controller": ["lqr"]}}, "unknown controller 'lqr'"),
    ({"grid": {"gains.speed_gain": [1]}}, "unknown gain 'speed_gain'"),
    ({"grid": {"gains.slip_gain": [-1]}}, "slip_gain"),
    ({"grid": {"maneuver": ["loop"]}}, "has no maneuver 'loop'"),
    ({"grid": {"parameter_set": ["lab"]}}, "unknown parameter set 'lab'"),
    ({"grid": {"plant.brake_limit": [1]}}, "unknown plant limit 'brake_limit'"),
    ({"grid": {"params.wheel_count": [4]}}, "wheel_count"),
    ({"grid": {"start": ["warm"]}}, "start = 'warm'"),
    ({"grid": {"controller": ["pi"]}, "metrics": ["fun"]}, "unknown metric 'fun'"),
    ({}, "names no runs"),
]


@pytest.mark.parametrize("data,named", BAD, ids=[b[1] for b in BAD])
def test_a_bad_spec_is_one_line_naming_it_and_runs_nothing(
    spec_dir, data, named, capsys, monkeypatch
):
    def no_run(*args, **kwargs):
        raise AssertionError("a run started for a bad spec")

    monkeypatch.setattr(engine, "execute", no_run)
    data = {**data, "fixed": {"maneuver_set": "maneuvers.yaml", "maneuver": "short_ramp"}}
    path = write_spec(spec_dir, data)
    code = cli.main([str(path), "--out", str(spec_dir / "out"), "--serial"])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert named in err and str(path) in err
    assert not (spec_dir / "out" / "results.parquet").exists()


def test_bad_yaml_and_missing_file_are_one_line(spec_dir):
    (spec_dir / "broken.yaml").write_text("grid: [unclosed\n")
    with pytest.raises(SweepSpecError, match="not valid YAML"):
        load_spec(spec_dir / "broken.yaml")
    with pytest.raises(SweepSpecError, match="cannot read"):
        load_spec(spec_dir / "absent.yaml")
    # A binary spec raised UnicodeDecodeError.
    (spec_dir / "binary.yaml").write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff")
    with pytest.raises(SweepSpecError, match=r"not a text \(UTF-8\) YAML file"):
        load_spec(spec_dir / "binary.yaml")


def test_a_spec_of_more_runs_than_the_limit_is_refused_before_it_is_expanded(
    spec_dir, capsys, monkeypatch
):
    # 10 axes of 4 values: 4**10 ≈ 10⁶ runs, counted, not expanded (that took minutes).
    grid = {f"gains.k{axis}": [1.0, 2.0, 3.0, 4.0] for axis in range(10)}
    path = write_spec(
        spec_dir,
        {"fixed": {"maneuver_set": "maneuvers.yaml", "maneuver": "short_ramp"}, "grid": grid},
    )
    with pytest.raises(SweepSpecError, match="names 1048576 runs, more than the limit of 10000"):
        load_spec(path)
    monkeypatch.setattr(engine, "execute", lambda *a, **k: pytest.fail("a run started"))
    assert cli.main([str(path), "--out", str(spec_dir / "out"), "--serial"]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "--max-runs N raises it" in line and str(path) in line
    # The limit is the flag's: the 8-run grid is refused below 8 and read at 8.
    small = write_spec(spec_dir, grid_2x2x2(), name="small.yaml")
    with pytest.raises(SweepSpecError, match="names 8 runs, more than the limit of 7"):
        load_spec(small, max_runs=7)
    assert len(load_spec(small, max_runs=8).runs) == 8


def test_a_sweep_says_how_many_runs_it_names_before_it_checks_them(spec_dir, capsys, monkeypatch):
    """The count comes before the expansion, which checks every run (10⁴ runs: 5 s; 10⁶ under
    a raised --max-runs: minutes): here 4**10 runs whose first names a gain no controller has."""
    grid = {f"gains.k{axis}": [1.0, 2.0, 3.0, 4.0] for axis in range(10)}
    path = write_spec(
        spec_dir,
        {"fixed": {"maneuver_set": "maneuvers.yaml", "maneuver": "short_ramp"}, "grid": grid},
    )
    monkeypatch.setattr(engine, "execute", lambda *a, **k: pytest.fail("a run started"))
    out = spec_dir / "out"
    assert cli.main([str(path), "--out", str(out), "--serial", "--max-runs", "2000000"]) == 2
    captured = capsys.readouterr()
    assert captured.out == f"sweep {path}: 1048576 runs named; checking each before any starts\n"
    (line,) = captured.err.strip().splitlines()
    assert "run 1 (" in line and "unknown gain 'k0'" in line, line
    counts: list[int] = []
    assert len(load_spec(write_spec(spec_dir, grid_2x2x2()), announce=counts.append).runs) == 8
    assert counts == [8]


def test_the_cache_key_follows_the_installed_sources_and_the_files_a_run_names(
    spec_dir, tmp_path, monkeypatch
):
    """A changed source of a package a run executes, or a changed maneuver file: a new key."""
    import importlib.util
    import shutil
    import types

    from tirebench_bringup.sweep import cache

    spec = load_spec(write_spec(spec_dir, grid_2x2x2()))
    run = spec.runs[0]
    copy = tmp_path / "tirebench_control"
    shutil.copytree(
        importlib.util.find_spec("tirebench_control").submodule_search_locations[0], copy
    )
    real = importlib.util.find_spec

    def find_spec(name, *args):
        if name == "tirebench_control":
            return types.SimpleNamespace(submodule_search_locations=[str(copy)])
        return real(name, *args)

    monkeypatch.setattr(importlib.util, "find_spec", find_spec)
    cache.source_digest.cache_clear()
    try:
        before = cache.run_key(run, 1e-3, 0.01)
        assert cache.run_key(run, 1e-3, 0.01) == before
        with open(copy / "backstepping.py", "a") as source:
            source.write("\n# an edit\n")
        cache.source_digest.cache_clear()
        after_source = cache.run_key(run, 1e-3, 0.01)
        assert after_source != before
        with open(spec_dir / "maneuvers.yaml", "a") as maneuvers:
            maneuvers.write("\n# an edit\n")
        assert cache.run_key(run, 1e-3, 0.01) != after_source
        assert cache.run_key(run, 2e-3, 0.01) != cache.run_key(run, 1e-3, 0.01)
    finally:
        cache.source_digest.cache_clear()


def test_a_sweep_onto_a_full_disk_is_one_line_naming_the_file(spec_dir, capsys):
    """A 64 KiB tmpfs as --out fills with the cache, table, figures and report: exit 2, one
    line naming what could not be written, no traceback and no temporary file left."""
    spec = write_spec(
        spec_dir,
        {
            "fixed": {"maneuver_set": "maneuvers.yaml", "maneuver": "short_ramp"},
            "grid": {"controller": ["backstepping", "pi"]},
        },
    )
    with small_tmpfs("64k") as disk:
        out = disk / "out"
        assert cli.main([str(spec), "--out", str(out), "--serial", "--quiet"]) == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err
        (line,) = err.strip().splitlines()
        assert line.startswith("tirebench sweep: ") and str(out) in line, line
        assert not [p for p in out.rglob("*") if p.name.endswith(".partial")]

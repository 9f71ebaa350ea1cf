"""A seeded corpus of damaged bags, made from intact recorded bags.

Given an intact bag directory (and optionally a second bag of another run),
:func:`generate` writes cases under an output directory, each a bag
directory (or a file) that a tool should either read correctly, read with a
warning whose numbers equal the intact bag's over what it covers, or refuse
with a one-line error:

- ``truncated``: the recorder killed at an offset (≥ 50 offsets, including
  inside the MCAP header and the first records), no ``metadata.yaml``;
- ``flip``: 1, 20 or 200 random bit flips anywhere in the file (the header,
  chunks, message indexes that no CRC covers, metadata records, summary),
  10 seeds each, ``metadata.yaml`` kept;
- ``index_flip``: flips only inside message index records;
- ``metadata``: garbage, binary, empty and wrongly structured ``metadata.yaml``;
- ``mixed``: the files of two runs in one directory (with and without
  ``metadata.yaml``), a file without a run identity beside one with it;
- ``empty``: a 0-byte ``.mcap`` file, a directory with one.

The same seed gives the same corpus.  ``python tools/bag_fault_corpus.py
BAG OUT [--other BAG2] [--quick]`` writes it and prints a JSON listing;
``tests/tirebench_bringup/test_bag_faults.py`` runs a reduced corpus through
every reader, ``bench/bench_bag_faults.py`` the full one.
"""

from __future__ import annotations

import argparse
import json
import random
import shutil
import struct
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

MAGIC = b"\x89MCAP0\r\n"


@dataclass
class Case:
    """One damaged input: ``path`` is what the tools are given."""

    name: str
    kind: str
    path: str
    detail: str


def _mcap(bag: Path) -> Path:
    files = sorted(bag.glob("*.mcap"))
    if len(files) != 1:
        raise SystemExit(f"{bag}: the corpus needs a bag with one .mcap file, it has {len(files)}")
    return files[0]


def _copy_bag(bag: Path, target: Path, data: bytes | None = None, metadata: bool = True) -> Path:
    target.mkdir(parents=True)
    source = _mcap(bag)
    (target / f"{target.name}_0.mcap").write_bytes(source.read_bytes() if data is None else data)
    if metadata and (bag / "metadata.yaml").exists():
        text = (bag / "metadata.yaml").read_text().replace(source.name, f"{target.name}_0.mcap")
        (target / "metadata.yaml").write_text(text)
    return target


def message_index_ranges(data: bytes) -> list[tuple[int, int]]:
    """Byte ranges of the message index records (opcode 0x07) of an intact file."""
    out, position = [], len(MAGIC)
    while position + 9 <= len(data):
        opcode = data[position]
        (length,) = struct.unpack_from("<Q", data, position + 1)
        if opcode == 0x07:
            out.append((position, position + 9 + length))
        if opcode == 0x0F:
            break
        position += 9 + length
    return out


def truncation_offsets(size: int, count: int, rng: random.Random) -> list[int]:
    """``count`` cut offsets: every one of the first bytes (magic, header), then spread over the
    file."""
    head = list(range(0, min(24, size)))
    spread = sorted(rng.sample(range(24, size), min(max(count - len(head), 0), size - 24)))
    return sorted(set(head + spread))[: max(count, 50)]


def flip_bits(
    data: bytes, flips: int, rng: random.Random, ranges: list[tuple[int, int]] | None = None
) -> bytes:
    out = bytearray(data)
    for _ in range(flips):
        if ranges:
            start, end = rng.choice(ranges)
            position = rng.randrange(start, end)
        else:
            position = rng.randrange(len(out))
        out[position] ^= 1 << rng.randrange(8)
    return bytes(out)


GARBAGE_METADATA = {
    "binary": bytes(range(256)) * 4,
    "text_garbage": b"this is not yaml: [unclosed\n  - {\n",
    "empty": b"",
    "a_list": b"- 1\n- 2\n",
    "no_top_key": b"version: 9\nstorage_identifier: mcap\n",
    "wrong_types": (
        b"rosbag2_bagfile_information:\n  version: nine\n  storage_identifier: mcap\n"
        b"  duration: {nanoseconds: x}\n  starting_time: {nanoseconds_since_epoch: 0}\n"
        b"  message_count: -1\n  relative_file_paths: 7\n  files: 3\n"
    ),
    "files_not_paths": (
        b"rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n"
        b"  duration: {nanoseconds: 0}\n  starting_time: {nanoseconds_since_epoch: 0}\n"
        b"  message_count: 0\n  relative_file_paths: [[1, 2], {a: b}]\n"
    ),
    # The real document with custom_data that does not parse (built below).
    "custom_data_garbage": None,
}


def generate(
    bag: Path,
    out: Path,
    *,
    other: Path | None = None,
    seed: int = 20261216,
    truncations: int = 50,
    flip_counts: tuple[int, ...] = (1, 20, 200),
    seeds: int = 10,
    index_flips: int = 5,
) -> list[Case]:
    """Write the corpus (module docstring) under ``out`` (must not exist); returns its cases."""
    rng = random.Random(seed)
    out.mkdir(parents=True)
    data = _mcap(bag).read_bytes()
    cases: list[Case] = []
    for offset in truncation_offsets(len(data), truncations, rng):
        name = f"truncated_{offset}"
        path = _copy_bag(bag, out / name, data[:offset], metadata=False)
        cases.append(Case(name, "truncated", str(path), f"cut at byte {offset} of {len(data)}"))
    for flips in flip_counts:
        for index in range(seeds):
            name = f"flip{flips}_seed{index}"
            damaged = flip_bits(data, flips, random.Random(seed * 1000 + flips * 17 + index))
            path = _copy_bag(bag, out / name, damaged)
            cases.append(Case(name, "flip", str(path), f"{flips} bit flips, seed {index}"))
    ranges = message_index_ranges(data)
    for index in range(index_flips if ranges else 0):
        name = f"index_flip_seed{index}"
        damaged = flip_bits(data, 10, random.Random(seed + 7 * index), ranges)
        path = _copy_bag(bag, out / name, damaged)
        cases.append(
            Case(name, "index_flip", str(path), "10 bit flips inside message index records")
        )
    for label, text in GARBAGE_METADATA.items():
        name = f"metadata_{label}"
        path = _copy_bag(bag, out / name, metadata=False)
        if text is None:
            original = (
                (bag / "metadata.yaml").read_text().replace(_mcap(bag).name, f"{name}_0.mcap")
            )
            text = original.replace(
                "tirebench.gains: ", "tirebench.gains: '[unclosed {' #", 1
            ).encode()
            text = text.replace(b"tirebench.start_time_ns: '", b"tirebench.start_time_ns: 'x", 1)
        (path / "metadata.yaml").write_bytes(text)
        cases.append(Case(name, "metadata", str(path), f"metadata.yaml: {label}"))
    if other is not None:
        for with_metadata in (False, True):
            name = f"mixed_runs{'_metadata' if with_metadata else ''}"
            path = out / name
            path.mkdir()
            shutil.copy(_mcap(bag), path / f"{name}_0.mcap")
            shutil.copy(_mcap(other), path / f"{name}_1.mcap")
            if with_metadata:
                text = (
                    (bag / "metadata.yaml")
                    .read_text()
                    .replace(f"- {_mcap(bag).name}", f"- {name}_0.mcap\n  - {name}_1.mcap")
                    .replace(f"path: {_mcap(bag).name}", f"path: {name}_0.mcap")
                )
                (path / "metadata.yaml").write_text(text)
            cases.append(Case(name, "mixed", str(path), "the files of two runs in one directory"))
    name = "empty_file"
    path = out / name
    path.mkdir()
    (path / f"{name}_0.mcap").write_bytes(b"")
    cases.append(Case(name, "empty", str(path), "a directory with a 0-byte .mcap"))
    name = "empty_beside"
    path = out / name
    path.mkdir()
    shutil.copy(_mcap(bag), path / f"{name}_0.mcap")
    (path / f"{name}_1.mcap").write_bytes(b"")
    cases.append(
        Case(
            name, "mixed", str(path), "an intact file and a 0-byte file (no run identity) beside it"
        )
    )
    bare = out / "bare_empty.mcap"
    bare.write_bytes(b"")
    cases.append(Case("bare_empty", "empty", str(bare), "a 0-byte .mcap file given directly"))
    return cases


# -- running the corpus through the tools -------------------------------------------------
@dataclass
class Outcome:
    """What one tool did with one case: ``ok`` (no warning, the intact bag's result), ``warned`` (a
    warning, numbers equal to the intact bag's over what it covers), ``refused`` (a one-line error),
    or ``FAIL`` with the problem."""

    case: str
    tool: str
    result: str
    detail: str = ""


def _fields_equal(a, b) -> bool:
    import numpy as np

    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return False
    if a.dtype.kind == "f" or b.dtype.kind == "f":
        return bool(np.array_equal(a.astype(float), b.astype(float), equal_nan=True))
    return bool(np.array_equal(a, b))


def _covered_equal(values, reference, warned: bool) -> bool:
    """Equal where the case has a value; NaN (not in the bag) only allowed with a warning."""
    import numpy as np

    values, reference = np.asarray(values), np.asarray(reference)
    if values.dtype.kind != "f":
        return _fields_equal(values, reference)
    missing = np.isnan(values) & ~np.isnan(reference.astype(float))
    if missing.any() and not warned:
        return False
    return _fields_equal(values[~missing], reference[~missing])


def compare_with_intact(bag, intact) -> str | None:
    """Every message of ``bag`` equals the intact bag's message with the same topic and log time,
    on every
    field; returns the first difference (None: none)."""
    import numpy as np

    for name, topic in bag.topics.items():
        if name not in intact.topics:
            return f"topic {name} is not in the intact bag"
        reference = intact.topics[name]
        rows = np.searchsorted(reference.log_time, topic.log_time)
        rows = np.clip(rows, 0, max(len(reference) - 1, 0))
        if len(topic) and (
            len(reference) == 0 or not np.array_equal(reference.log_time[rows], topic.log_time)
        ):
            return f"{name}: messages with log times the intact bag does not have"
        for field_name, values in topic.fields.items():
            if field_name not in reference.fields:
                return f"{name}: field {field_name} not in the intact bag"
            if not _fields_equal(values, reference.fields[field_name][rows]):
                return f"{name}.{field_name} differs from the intact bag"
    return None


def _capture(function, *args):
    """(return value, stderr text, exception or None) of ``function(*args)``."""
    import contextlib
    import io
    import warnings

    stream = io.StringIO()
    with (
        contextlib.redirect_stderr(stream),
        contextlib.redirect_stdout(io.StringIO()),
        warnings.catch_warnings(),
    ):
        warnings.simplefilter("ignore")
        try:
            return function(*args), stream.getvalue(), None
        except SystemExit as error:
            return error.code, stream.getvalue(), None
        except Exception as error:  # noqa: BLE001 - a traceback is what the corpus looks for
            import traceback

            return None, stream.getvalue() + traceback.format_exc(), error


def _error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.strip() and ": warning: " not in line]


def check_loader(case: Case, intact) -> list[Outcome]:
    import warnings

    from tirebench_bag import BagError, load_bag

    out = []
    for policy in ("refuse", "skip"):
        tool = f"load_bag[{policy}]"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                bag = load_bag(case.path, damaged=policy)
            except BagError as error:
                text = str(error)
                out.append(
                    Outcome(
                        case.name,
                        tool,
                        "refused" if "\n" not in text else "FAIL",
                        text if "\n" not in text else f"multi-line error: {text!r}",
                    )
                )
                continue
            except Exception as error:  # noqa: BLE001
                out.append(Outcome(case.name, tool, "FAIL", f"{type(error).__name__}: {error}"))
                continue
        problem = compare_with_intact(bag, intact)
        if problem:
            out.append(Outcome(case.name, tool, "FAIL", problem))
        elif policy == "refuse" and bag.damage:
            out.append(
                Outcome(case.name, tool, "FAIL", "damaged bag read although refuse was asked")
            )
        elif not bag.warnings and bag.message_count != intact.message_count:
            out.append(
                Outcome(
                    case.name,
                    tool,
                    "FAIL",
                    f"{bag.message_count} messages without a warning, "
                    f"the intact bag has {intact.message_count}",
                )
            )
        else:
            out.append(Outcome(case.name, tool, "warned" if bag.warnings else "ok"))
    return out


def _metrics_equal(a, b) -> bool:
    import dataclasses
    import math

    for item in dataclasses.fields(a):
        x, y = getattr(a, item.name), getattr(b, item.name)
        if dataclasses.is_dataclass(x):
            if not _metrics_equal(x, y):
                return False
        elif isinstance(x, float) and isinstance(y, float):
            if not (x == y or (math.isnan(x) and math.isnan(y))):
                return False
        elif x != y:
            return False
    return True


def check_analysis(case: Case, intact_analysis, work: Path) -> list[Outcome]:
    import numpy as np

    from tirebench_bag import BagError
    from tirebench_bringup import analysis

    out = []
    code, stderr, error = _capture(
        analysis.main,
        [case.path, "--out", str(work / f"{case.name}_report"), "--no-figures", "--no-csv"],
    )
    errors = _error_lines(stderr)
    if error is not None or code not in (0, 1, 2):
        out.append(Outcome(case.name, "analyze", "FAIL", f"exit {code}: {stderr[-600:]}"))
    elif code != 0 and len(errors) != 1:
        out.append(
            Outcome(case.name, "analyze", "FAIL", f"exit {code} without one error line: {stderr!r}")
        )
    else:
        out.append(
            Outcome(
                case.name,
                "analyze",
                "refused" if code else ("warned" if ": warning: " in stderr else "ok"),
                errors[0] if code else "",
            )
        )
    # The numbers: analysed on the intact chunks, every per-step value is the intact bag's.
    # (The default, refusing policy is what analyze's main ran above.)
    for tool, damaged in (("analyze_bag[skip]", "skip"),):
        result, stderr, error = _capture(lambda: analysis.analyze_bag(case.path, damaged=damaged))  # noqa: B023 (called in this iteration)
        if error is not None:
            if isinstance(error, (BagError, analysis.AnalysisError)) and "\n" not in str(error):
                out.append(Outcome(case.name, tool, "refused", str(error)))
            else:
                out.append(Outcome(case.name, tool, "FAIL", stderr[-600:]))
            continue
        signals, reference = result.signals, intact_analysis.signals
        rows = np.searchsorted(reference.step, signals.step)
        if np.any(rows >= len(reference.step)) or not np.array_equal(
            reference.step[np.minimum(rows, len(reference.step) - 1)], signals.step
        ):
            out.append(
                Outcome(case.name, tool, "FAIL", "steps the intact bag's analysis does not have")
            )
            continue
        bad = [
            f"{group}.{name}"
            for group in ("plant", "reference", "controller", "command")
            for name, values in getattr(signals, group).items()
            if not _covered_equal(
                values, getattr(reference, group)[name][rows], bool(result.warnings)
            )
        ]
        if bad:
            out.append(
                Outcome(case.name, tool, "FAIL", f"values differ from the intact bag's: {bad[:4]}")
            )
            continue
        if not result.warnings and not _metrics_equal(result.metrics, intact_analysis.metrics):
            out.append(
                Outcome(
                    case.name,
                    tool,
                    "FAIL",
                    "metrics differ from the intact bag's without a warning",
                )
            )
            continue
        if not result.warnings and result.params.name != intact_analysis.params.name:
            out.append(Outcome(case.name, tool, "FAIL", "another parameter set without a warning"))
            continue
        out.append(Outcome(case.name, tool, "warned" if result.warnings else "ok"))
    return out


def check_recover(case: Case, intact, work: Path) -> list[Outcome]:
    import warnings

    from tirebench_bag import load_bag
    from tirebench_bringup import recover

    target = work / f"{case.name}_recovered"
    code, stderr, error = _capture(recover.main, [case.path, "-o", str(target)])
    if error is not None or code not in (0, 2):
        return [Outcome(case.name, "recover", "FAIL", f"exit {code}: {stderr[-600:]}")]
    if code:
        errors = _error_lines(stderr)
        return [
            Outcome(case.name, "recover", "refused" if len(errors) == 1 else "FAIL", stderr.strip())
        ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            bag = load_bag(target)
        except Exception as problem:  # noqa: BLE001
            return [
                Outcome(case.name, "recover", "FAIL", f"the recovered bag does not load: {problem}")
            ]
    difference = compare_with_intact(bag, intact)
    if difference:
        return [Outcome(case.name, "recover", "FAIL", f"recovered bag: {difference}")]
    if not bag.complete or bag.damage:
        return [
            Outcome(case.name, "recover", "FAIL", "the recovered bag is not complete and intact")
        ]
    return [Outcome(case.name, "recover", "warned" if "warning" in stderr else "ok")]


def check_replay(case: Case) -> list[Outcome]:
    from tirebench_bag import BagError
    from tirebench_bag.loader import read_raw
    from tirebench_bringup import replay

    out = []
    for damaged in ("refuse", "skip"):
        for clock in ("log", "sim"):
            tool = f"replay[{clock},{damaged}]"
            try:
                import warnings

                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    raw = read_raw(case.path, damaged=damaged)
                plan = replay.plan_replay(raw, clock=clock)
                offsets = [m[0] for m in plan.messages]
                if offsets and (min(offsets) < 0 or max(offsets) > 3600):
                    out.append(
                        Outcome(case.name, tool, "FAIL", f"replay would last {max(offsets):.0f} s")
                    )
                    continue
                out.append(Outcome(case.name, tool, "warned" if raw.warnings else "ok"))
            except BagError as error:
                out.append(
                    Outcome(
                        case.name, tool, "refused" if "\n" not in str(error) else "FAIL", str(error)
                    )
                )
            except Exception as error:  # noqa: BLE001
                out.append(Outcome(case.name, tool, "FAIL", f"{type(error).__name__}: {error}"))
    return out


def check_fit(case: Case, intact_run) -> list[Outcome]:
    import numpy as np

    from tirebench_identification import fit_cli
    from tirebench_identification.run_data import RunDataError, load_run

    run, stderr, error = _capture(load_run, case.path)
    if error is not None:
        if not isinstance(error, RunDataError) or "\n" in str(error):
            return [Outcome(case.name, "fit", "FAIL", stderr[-600:])]
        code, stderr, error = _capture(fit_cli.main, [case.path, "--model", "burckhardt"])
        if error is not None or code != 2 or len(_error_lines(stderr)) != 1:
            return [
                Outcome(
                    case.name, "fit", "FAIL", f"load_run refused, fit exit {code}: {stderr[-600:]}"
                )
            ]
        return [Outcome(case.name, "fit", "refused", _error_lines(stderr)[0])]
    speeds = intact_run.tire_speed
    starts = np.flatnonzero(speeds == run.tire_speed[0])
    for start in starts:
        end = start + len(run.tire_speed)
        if end <= len(speeds) and all(
            _fields_equal(getattr(run, name), getattr(intact_run, name)[start:end])
            for name in (
                "tire_speed",
                "roller_speed",
                "current",
                "slip_velocity",
                "friction_coefficient",
            )
        ):
            return [Outcome(case.name, "fit", "ok" if end - start == len(speeds) else "warned")]
    return [Outcome(case.name, "fit", "FAIL", "the run's samples are not the intact bag's")]


def run_corpus(
    cases: list[Case],
    intact_bag: Path,
    work: Path,
    tools: tuple[str, ...] = ("loader", "analyze", "recover", "replay", "fit"),
) -> list[Outcome]:
    """Every case through every tool (see :class:`Outcome`)."""
    import warnings

    from tirebench_bag import load_bag
    from tirebench_bringup import analysis
    from tirebench_identification.run_data import load_run

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        intact = load_bag(intact_bag)
        intact_analysis = analysis.analyze_bag(intact_bag)
        intact_run = load_run(intact_bag)
    work.mkdir(parents=True, exist_ok=True)
    outcomes: list[Outcome] = []
    for case in cases:
        if "loader" in tools:
            outcomes += check_loader(case, intact)
        if "analyze" in tools:
            outcomes += check_analysis(case, intact_analysis, work)
        if "recover" in tools:
            outcomes += check_recover(case, intact, work)
        if "replay" in tools:
            outcomes += check_replay(case)
        if "fit" in tools:
            outcomes += check_fit(case, intact_run)
    return outcomes


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="an intact bag directory with one .mcap file")
    parser.add_argument("out", type=Path, help="output directory (must not exist)")
    parser.add_argument("--other", type=Path, help="a bag of another run (mixed-run cases)")
    parser.add_argument("--seed", type=int, default=20261216)
    args = parser.parse_args(argv)
    cases = generate(args.bag, args.out, other=args.other, seed=args.seed)
    print(json.dumps([asdict(c) for c in cases], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

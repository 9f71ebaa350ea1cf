"""Running the fault corpus (:mod:`bag_fault_corpus`) through the tools that read bags.

Each tool's outcome for a case is an :class:`Outcome`: ``ok`` (no warning, the intact bag's
result), ``warned`` (a warning, numbers equal to the intact bag's over what they cover),
``refused`` (a one-line error, nothing changed) or ``FAIL`` with the problem.  The tools: the
loader (both damage policies), analyze (its command and ``analyze_bag`` with skipped damage),
info, recover (into a new bag) and recover in place (the original kept beside the result, no
scratch directory left), replay's reader and planner, fit's reader.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol


class Case(Protocol):
    """A case of the corpus (``bag_fault_corpus.Case``)."""

    name: str
    kind: str
    path: str
    detail: str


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


def _capture(function, *args, stdout=None):
    """(return value, stderr text, exception or None) of ``function(*args)``; what it prints
    goes to ``stdout`` (a text stream; default: discarded)."""
    import contextlib
    import io
    import warnings

    stream = io.StringIO()
    with (
        contextlib.redirect_stderr(stream),
        contextlib.redirect_stdout(stdout if stdout is not None else io.StringIO()),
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
    left = sorted(p.name for p in work.glob(".tirebench-recover-*"))
    if left:
        return [Outcome(case.name, "recover", "FAIL", f"scratch left behind: {left}")]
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


def _files(path: Path) -> dict[str, bytes]:
    """Every file of a bag directory (or the one file) by name, with its bytes."""
    if path.is_file():
        return {path.name: path.read_bytes()}
    return {p.name: p.read_bytes() for p in sorted(path.iterdir()) if p.is_file()}


def check_recover_in_place(case: Case, intact, work: Path) -> list[Outcome]:
    """``tirebench recover --in-place`` on a copy of the case: refused with the copy unchanged,
    or the recovered bag in its place, intact and equal to the intact bag over what it holds,
    and the original, byte for byte, under the name printed; never a scratch directory left."""
    import io
    import shutil
    import warnings

    from tirebench_bag import load_bag
    from tirebench_bringup import recover

    tool, source = "recover --in-place", Path(case.path)
    place = work / "in_place"
    place.mkdir(parents=True, exist_ok=True)
    copy = place / source.name
    if source.is_dir():
        shutil.copytree(source, copy)
    else:
        shutil.copy(source, copy)
    before = _files(copy)
    printed = io.StringIO()
    code, stderr, error = _capture(recover.main, [str(copy), "--in-place"], stdout=printed)
    left = sorted(p.name for p in place.glob(".tirebench-recover-*"))
    if error is not None or code not in (0, 2) or left:
        return [Outcome(case.name, tool, "FAIL", f"exit {code}, scratch {left}: {stderr[-600:]}")]
    kept = copy.with_name(copy.name + ".original")
    if code:
        if len(_error_lines(stderr)) != 1 or _files(copy) != before or kept.exists():
            return [Outcome(case.name, tool, "FAIL", f"refused, but not cleanly: {stderr!r}")]
        return [Outcome(case.name, tool, "refused", _error_lines(stderr)[0])]
    if f"kept in {kept}" not in printed.getvalue() or _files(kept) != before:
        return [Outcome(case.name, tool, "FAIL", f"the original is not kept at {kept}, as printed")]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            bag = load_bag(copy)
        except Exception as problem:  # noqa: BLE001
            return [Outcome(case.name, tool, "FAIL", f"the recovered bag does not load: {problem}")]
    difference = compare_with_intact(bag, intact)
    if difference or not bag.complete or bag.damage:
        return [Outcome(case.name, tool, "FAIL", difference or "the result is not complete")]
    return [Outcome(case.name, tool, "warned" if "warning" in stderr else "ok")]


def check_info(case: Case) -> list[Outcome]:
    """``tirebench info``: one line when it refuses; else, for a bag not closed cleanly, the
    count of readable messages it prints is what the loader reads (every topic)."""
    import warnings

    from tirebench_bag import BagError, load_bag
    from tirebench_bringup import info

    lines, stderr, error = _capture(info.info_lines, Path(case.path))
    if error is not None:
        if isinstance(error, (BagError, OSError)) and "\n" not in str(error):
            return [Outcome(case.name, "info", "refused", str(error))]
        return [Outcome(case.name, "info", "FAIL", stderr[-600:])]
    text = "\n".join(lines)
    if " it file " in text or "Recovered 0 messages" in text:
        return [Outcome(case.name, "info", "FAIL", f"garbled warning: {text[:300]}")]
    readable = [line for line in lines if line.startswith("readable: ")]
    if readable:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = load_bag(case.path)
        said = int(readable[0].split()[1])
        if said != loaded.message_count:
            return [
                Outcome(
                    case.name,
                    "info",
                    "FAIL",
                    f"info says {said} messages are readable, the loader reads "
                    f"{loaded.message_count}",
                )
            ]
    warned = any(line.startswith("warning: ") for line in lines)
    return [Outcome(case.name, "info", "warned" if warned or readable else "ok")]


def check_replay(case: Case) -> list[Outcome]:
    """Replay's reader under each damage policy, and its planner for each clock (the plan is a
    pure function of what was read, so each policy's bag is read once)."""
    import warnings

    from tirebench_bag import BagError
    from tirebench_bag.loader import read_raw
    from tirebench_bringup import replay

    out = []
    for damaged in ("refuse", "skip"):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                raw = read_raw(case.path, damaged=damaged)
        except BagError as error:
            result = "refused" if "\n" not in str(error) else "FAIL"
            out += [
                Outcome(case.name, f"replay[{clock},{damaged}]", result, str(error))
                for clock in ("log", "sim")
            ]
            continue
        except Exception as error:  # noqa: BLE001
            out += [
                Outcome(
                    case.name,
                    f"replay[{clock},{damaged}]",
                    "FAIL",
                    f"{type(error).__name__}: {error}",
                )
                for clock in ("log", "sim")
            ]
            continue
        for clock in ("log", "sim"):
            tool = f"replay[{clock},{damaged}]"
            try:
                plan = replay.plan_replay(raw, clock=clock)
            except Exception as error:  # noqa: BLE001
                out.append(Outcome(case.name, tool, "FAIL", f"{type(error).__name__}: {error}"))
                continue
            offsets = [m[0] for m in plan.messages]
            if offsets and (min(offsets) < 0 or max(offsets) > 3600):
                out.append(
                    Outcome(case.name, tool, "FAIL", f"replay would last {max(offsets):.0f} s")
                )
            else:
                out.append(Outcome(case.name, tool, "warned" if raw.warnings else "ok"))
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
    tools: tuple[str, ...] = ("loader", "analyze", "info", "recover", "in_place", "replay", "fit"),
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
        if "info" in tools:
            outcomes += check_info(case)
        if "recover" in tools:
            outcomes += check_recover(case, intact, work)
        if "in_place" in tools:
            outcomes += check_recover_in_place(case, intact, work)
        if "replay" in tools:
            outcomes += check_replay(case)
        if "fit" in tools:
            outcomes += check_fit(case, intact_run)
    return outcomes

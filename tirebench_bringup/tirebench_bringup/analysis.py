"""``tirebench analyze BAG...``: metrics, figures and a report of recorded runs.

For each bag:

1. load it into numpy arrays per topic and field (:func:`tirebench_bag.load_bag`;
   a bag cut short is read up to its last complete chunk, with a warning);
2. join ``PlantState``, ``Reference``, ``ControllerState`` (and
   ``MotorCommand``) by plant step over the maneuver — the steps from the
   first reference sample to the one marked ``done``
   (:func:`tirebench_bringup.run_signals.run_signals`);
3. find the bench it ran with (:mod:`.run_parameters`), turn the signals into
   the per-sample series of the offline closed loop
   (:func:`tirebench_bringup.run_metrics.closed_loop_series`) and compute the
   docs/model.md §6 metrics with the controller library's own function,
   :func:`tirebench_control.closed_loop.compute_metrics` — the one
   :func:`~tirebench_control.closed_loop.run_closed_loop` uses, so a lockstep
   recording and the offline run of the same maneuver give the same numbers;
4. draw the thesis's Chapter 5 figure set (:mod:`.figures`), export the
   signals as CSV and write a one-page Markdown report (:mod:`.report`).

Given several bags, the figures overlay them and the report tabulates their
metrics side by side (e.g. backstepping vs PI, corrected vs thesis form).

The message semantics the join relies on are stated in :mod:`.run_signals`.

Exit status: 0 done; 1 a bag lacks a needed topic or holds nothing to
analyse (the message names it); 2 bad arguments or a bad bag: unreadable,
damaged (``--skip-damaged`` analyses its intact chunks), files of several runs.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from tirebench_bag import Bag, BagError, MissingTopicError, load_bag
from tirebench_bringup.report import write_report
from tirebench_bringup.run_analysis import AnalysisError, RunAnalysis, one_line
from tirebench_bringup.run_metrics import closed_loop_series, measured_part, run_metrics
from tirebench_bringup.run_parameters import bench_parameters_of
from tirebench_bringup.run_signals import DEFAULT_NAMESPACE, REFERENCE_FIELDS, run_signals
from tirebench_model.cli_flags import DEPRECATED_OUT, add_out_option, add_params_option

__all__ = [
    "REFERENCE_FIELDS",
    "AnalysisError",
    "analyze_bag",
    "bench_parameters_of",
    "build_parser",
    "closed_loop_series",
    "default_label",
    "main",
    "run_signals",
]


def analyze_bag(
    path: str | Path,
    *,
    label: str | None = None,
    params: str | None = None,
    namespace: str = DEFAULT_NAMESPACE,
    damaged: str = "refuse",
) -> RunAnalysis:
    """Load, join and measure one bag (steps 1–3 of the module docstring).

    ``damaged="skip"``: a bag with damaged chunks is analysed on its intact chunks (the
    warnings name the damage and the steps it removed); by default it is refused.

    Raises:
        BagError, MissingTopicError, AnalysisError: unreadable or damaged bag, missing topic,
            nothing to analyse.
    """
    path = Path(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # kept in bag.warnings and reported
        bag = load_bag(path, damaged=damaged)
    signals = run_signals(bag, namespace)
    bench = bench_parameters_of(bag, params)
    series = closed_loop_series(signals, bench)
    # Metrics over the valid part only: the steps before the first invalidating event.
    measured = measured_part(signals, bag.verdict)
    metrics = run_metrics(measured.signals, bench) if measured.signals is not None else None
    notes = [n for n in (bench.motor_note(),) if n]
    return RunAnalysis(
        label or default_label(bag, path),
        bag,
        signals,
        series,
        metrics,
        bench,
        notes,
        verdict=bag.verdict,
        metric_steps=measured.steps,
        metrics_unavailable=measured.unavailable,
    )


def default_label(bag: Bag, path: Path) -> str:
    """The bag's name, with the controller and maneuver its run metadata names."""
    run = bag.run
    parts = [p for p in ((run.controller if run else ""), (run.maneuver if run else "")) if p]
    name = path.name if path.name not in ("bag", "") else path.parent.name
    return f"{name} ({', '.join(parts)})" if parts else name


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tirebench analyze",
        description="Metrics (docs/model.md §6), the thesis's Chapter 5 figures, CSV and a "
        "one-page report of recorded runs; several bags are overlaid and compared side by side.",
    )
    parser.add_argument("bags", nargs="+", type=Path, help="bag directories (or .mcap files)")
    add_out_option(
        parser,
        type=Path,
        help="output directory (default: <first bag>_report)",
        deprecated=DEPRECATED_OUT,
    )
    parser.add_argument("--label", action="append", default=[], help="label of each bag, in order")
    add_params_option(
        parser,
        default=None,
        help="bench parameter set to use instead of the one stored in the bags",
        deprecated=("--parameters", "--bench"),
    )
    parser.add_argument(
        "--namespace", default=DEFAULT_NAMESPACE, help="namespace of the tirebench topics"
    )
    parser.add_argument("--no-figures", action="store_true", help="skip the figures")
    parser.add_argument("--no-csv", action="store_true", help="skip the CSV export")
    parser.add_argument(
        "--skip-damaged",
        action="store_true",
        help="analyse a damaged bag (chunks failing their CRC) on its intact chunks, with a "
        "warning naming the missing steps (default: refuse it)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.label and len(args.label) != len(args.bags):
        parser.error(f"give one --label per bag ({len(args.bags)} bags, {len(args.label)} labels)")
    analyses = []
    for index, path in enumerate(args.bags):
        try:
            analyses.append(
                analyze_bag(
                    path,
                    label=args.label[index] if args.label else None,
                    params=args.params,
                    namespace=args.namespace,
                    damaged="skip" if args.skip_damaged else "refuse",
                )
            )
        except (MissingTopicError, AnalysisError) as error:
            print(f"tirebench analyze: {one_line(error)}", file=sys.stderr)
            return 1
        except (BagError, OSError) as error:
            print(f"tirebench analyze: {one_line(error)}", file=sys.stderr)
            return 2
        for warning in analyses[-1].warnings:
            print(f"tirebench analyze: warning: {warning}", file=sys.stderr)
    out = args.out or args.bags[0].with_name(args.bags[0].name + "_report")
    try:
        report = write_report(analyses, out, figures=not args.no_figures, csv=not args.no_csv)
    except OSError as error:  # a full disk: the file is named, nothing truncated is left
        print(f"tirebench analyze: {one_line(error)}", file=sys.stderr)
        return 2
    print(f"report: {report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

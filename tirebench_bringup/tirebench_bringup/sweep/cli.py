"""``tirebench sweep SPEC.yaml --out DIR``: run a sweep, write its table, figures and report.

Exit status: 0 every run ran (whatever its verdict: invalid runs are rows); 2 a bad
spec or bad arguments (nothing ran); 3 some runs failed (rows with their reason);
5 a ``--verify`` run over DDS differed from its offline result.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

from tirebench_bringup.sweep.engine import SweepOutcome, run_sweep
from tirebench_bringup.sweep.results import figures, report, table, write_table
from tirebench_bringup.sweep.rows import metric_columns
from tirebench_bringup.sweep.spec import MAX_RUNS, SweepSpec, SweepSpecError, load_spec
from tirebench_bringup.sweep.verify import verify_runs
from tirebench_bringup.whole_files import written_whole

EXIT_OK, EXIT_USAGE, EXIT_FAILED_RUNS, EXIT_VERIFY = 0, 2, 3, 5


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tirebench sweep", description=__doc__.split("\n\n")[0].strip("`")
    )
    parser.add_argument("spec", type=Path, help="the sweep spec (YAML; README, 'Sweeps')")
    parser.add_argument("--out", type=Path, required=True, help="results directory (the cache)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--serial", action="store_true", help="run in this process, no Dask")
    where.add_argument(
        "--scheduler", metavar="tcp://HOST:8786", help="an existing Dask scheduler's address"
    )
    parser.add_argument(
        "--workers", type=int, help="local cluster size (default: one worker per core)"
    )
    parser.add_argument(
        "--dashboard", action="store_true", help="serve the local cluster's dashboard on :8787"
    )
    parser.add_argument("--series", action="store_true", help="keep every run's series")
    parser.add_argument(
        "--verify",
        type=int,
        default=0,
        metavar="K",
        help="re-run K runs through the nodes in lockstep and check them equal",
    )
    parser.add_argument(
        "--max-runs",
        type=int,
        default=MAX_RUNS,
        metavar="N",
        help=f"refuse a spec of more than N runs (default {MAX_RUNS})",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.workers is not None and args.workers < 1:
        print(f"tirebench sweep: --workers must be >= 1, got {args.workers}", file=sys.stderr)
        return EXIT_USAGE
    if args.verify < 0:
        print(f"tirebench sweep: --verify must be >= 0, got {args.verify}", file=sys.stderr)
        return EXIT_USAGE
    if args.max_runs < 1:
        print(f"tirebench sweep: --max-runs must be >= 1, got {args.max_runs}", file=sys.stderr)
        return EXIT_USAGE
    try:
        spec = load_spec(
            args.spec,
            metric_names=metric_columns(),
            max_runs=args.max_runs,
            announce=lambda count: print(
                f"sweep {args.spec}: {count} runs named; checking each before any starts",
                flush=True,
            ),
        )
    except SweepSpecError as error:
        print(f"tirebench sweep: {error}", file=sys.stderr)
        return EXIT_USAGE
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    print(
        f"sweep {spec.name!r}: {len(spec.runs)} runs"
        + (f" ({spec.duplicates} identical expansions listed once)" if spec.duplicates else "")
        + f"; swept {', '.join(spec.swept) or 'nothing'}"
    )
    try:
        outcome = run_sweep(
            spec,
            out,
            serial=args.serial,
            scheduler=args.scheduler,
            workers=args.workers,
            dashboard=args.dashboard,
            keep_series=True if args.series else None,
            progress=open("/dev/null", "w") if args.quiet else None,  # noqa: SIM115
        )
    except OSError as error:  # the cache on a full disk: what was cached stays whole
        print(f"tirebench sweep: {' '.join(str(error).split())}", file=sys.stderr)
        return EXIT_USAGE
    summary = (
        f"This invocation ran {outcome.computed} runs ({outcome.where}), took "
        f"{outcome.cached} from the cache, in {outcome.elapsed:.1f} s."
    )
    frame = table(outcome.rows, spec)
    try:
        parquet, csv, md = _write_outputs(frame, spec, outcome, out, summary)
    except OSError as error:  # a full disk: the file is named, nothing truncated is left
        print(f"tirebench sweep: {' '.join(str(error).split())}", file=sys.stderr)
        return EXIT_USAGE
    print(summary)
    counts = frame["status"].value_counts().to_dict()
    print(
        f"status: {', '.join(f'{k} {v}' for k, v in sorted(counts.items()))}; valid verdicts "
        f"{int(frame['verdict_valid'].fillna(False).sum())}; table {parquet} and {csv}; "
        f"report {md}"
    )
    code = EXIT_FAILED_RUNS if outcome.failed else EXIT_OK
    if args.verify:
        checks = verify_runs(spec, frame, args.verify, out / "verify")
        for check in checks:
            print(check.line())
        if any(not c.equal for c in checks):
            code = EXIT_VERIFY
    return code


if __name__ == "__main__":
    sys.exit(main())


def _write_outputs(
    frame: pd.DataFrame, spec: SweepSpec, outcome: SweepOutcome, out: Path, summary: str
) -> tuple[Path, Path, Path]:
    """The table, figures, report and ``sweep.json`` of a finished sweep; each file whole."""
    parquet, csv = write_table(frame, out)
    paths = figures(frame, spec, out)
    md = report(frame, spec, out, paths, summary)
    with written_whole(out / "sweep.json") as partial:
        partial.write_text(
            json.dumps(
                {
                    "spec": str(spec.source),
                    "runs": len(spec.runs),
                    "computed": outcome.computed,
                    "cached": outcome.cached,
                    "failed": outcome.failed,
                    "where": outcome.where,
                    "elapsed_s": outcome.elapsed,
                },
                indent=1,
            )
        )
    return parquet, csv, md

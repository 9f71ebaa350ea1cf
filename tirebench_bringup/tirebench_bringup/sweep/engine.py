"""Running a sweep's runs: serially, on a local Dask cluster, or on a Dask scheduler.

Every run missing from the cache (:mod:`.cache`) is one task,
:func:`tirebench_bringup.sweep.runs.execute`, named by its cache key.  Results are
written to the cache as they arrive (``as_completed``), so a sweep stopped at any
point keeps every finished run and a second invocation runs only what is missing.

Workers lost mid-sweep: the Dask scheduler gives their tasks to other workers (up to
``distributed.scheduler.allowed-failures`` times, default 3); a finished result
already with the engine is on disk and is never run again.  A task that still cannot
finish is a ``failed`` row naming the worker loss, not cached (the next invocation
tries it again).

The local cluster (default) is ``distributed.LocalCluster`` on 127.0.0.1: worker
processes, one thread each, one worker per core, no dashboard unless asked for.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from tirebench_bringup.sweep.cache import ResultCache, run_key
from tirebench_bringup.sweep.runs import execute
from tirebench_bringup.sweep.spec import RunSpec, SweepSpec


@dataclass
class SweepOutcome:
    """What one invocation did: every row (in run order), and how many ran here."""

    rows: list[dict[str, Any]]
    computed: int
    cached: int
    failed: int
    elapsed: float
    where: str
    keys_computed: list[str] = field(default_factory=list)


class Progress:
    """Runs done / failed / remaining and an ETA on one line (stderr by default)."""

    def __init__(self, total: int, stream: TextIO | None = None, every: float = 2.0) -> None:
        self.total = total
        self.done = 0
        self.failed = 0
        self.stream = stream if stream is not None else sys.stderr
        self.started = time.monotonic()
        self.every = every
        self.last = -math.inf
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def line(self) -> str:
        elapsed = time.monotonic() - self.started
        remaining = self.total - self.done
        if self.done and remaining:
            eta = f"ETA {elapsed / self.done * remaining:.0f} s"
        elif remaining:
            eta = "ETA n/a (no run finished yet)"
        else:
            eta = f"took {elapsed:.1f} s"
        return (
            f"sweep: {self.done}/{self.total} done, {self.failed} failed, "
            f"{remaining} remaining, {eta}"
        )

    def update(self, failed: bool) -> None:
        self.done += 1
        self.failed += int(failed)
        now = time.monotonic()
        if self.done == self.total or now - self.last >= self.every or self.tty:
            self.last = now
            end = "\n" if self.done == self.total or not self.tty else ""
            print(("\r" if self.tty else "") + self.line(), end=end, file=self.stream, flush=True)


def warm_up() -> None:
    """Import what a run uses (on a worker: ``client.run(warm_up)``), so a benchmark can time
    the cluster's start-up apart from its runs; a sweep need not call it."""
    import tirebench_bringup.sweep.runs  # noqa: F401
    import tirebench_bringup.verdict  # noqa: F401
    import tirebench_control.closed_loop  # noqa: F401
    import tirebench_control.controller_factory  # noqa: F401
    import tirebench_trajectory.feasibility  # noqa: F401
    import tirebench_trajectory.initial_state  # noqa: F401
    import tirebench_trajectory.maneuver_presets  # noqa: F401


def local_cluster(workers: int | None = None, dashboard: bool = False) -> Any:
    """``distributed.LocalCluster`` on 127.0.0.1, processes, one thread per worker."""
    from distributed import LocalCluster

    # distributed has no type hints for its cluster, client and as_completed.
    return LocalCluster(  # type: ignore[no-untyped-call]
        n_workers=workers or os.cpu_count() or 1,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:8787" if dashboard else None,
        silence_logs=40,  # warnings of a worker restart are the engine's to report
    )


def run_sweep(
    spec: SweepSpec,
    out_dir: Path,
    *,
    serial: bool = False,
    scheduler: str | None = None,
    client: Any = None,
    workers: int | None = None,
    dashboard: bool = False,
    keep_series: bool | None = None,
    progress: TextIO | None = None,
    on_submitted: Callable[[Any, list[Any]], None] | None = None,
) -> SweepOutcome:
    """Run every run of ``spec`` that the cache in ``out_dir`` does not hold.

    Args:
        serial: run here, one after the other (no Dask).
        scheduler: a Dask scheduler address (``tcp://HOST:8786``) instead of a local cluster.
        client: an existing ``distributed.Client`` (tests); overrides ``scheduler``.
        workers: local cluster size (default one per core).
        dashboard: serve the local cluster's dashboard on 127.0.0.1:8787.
        keep_series: keep per-run series (default: the spec's ``keep_series``).
        on_submitted: called with (client, futures) once the tasks are submitted (tests).
    """
    started = time.monotonic()
    keep = spec.keep_series if keep_series is None else keep_series
    cache = ResultCache(out_dir)
    keys = [run_key(run, spec.control_period, spec.max_share) for run in spec.runs]
    results: dict[str, dict[str, Any]] = {}
    from_cache: set[str] = set()
    pending: dict[str, RunSpec] = {}
    for run, key in zip(spec.runs, keys, strict=True):
        if key in results or key in pending:
            continue
        row = cache.get(key, need_series=keep)
        if row is not None:
            results[key] = row
            from_cache.add(key)
        else:
            pending[key] = run
    bar = Progress(len(pending), progress)
    computed: list[str] = []
    where = "cache"
    if pending and serial:
        where = "serial"
        for key, run in pending.items():
            row = execute(run, spec.control_period, spec.max_share, keep)
            cache.put(key, row)
            results[key] = row
            computed.append(key)
            bar.update(row["status"] == "failed")
    elif pending:
        with ExitStack() as stack:
            if client is None:
                from distributed import Client

                if scheduler is None:
                    cluster = stack.enter_context(local_cluster(workers, dashboard))
                    client = stack.enter_context(Client(cluster))  # type: ignore[no-untyped-call]
                    where = f"local cluster of {len(cluster.workers)} workers"
                else:
                    client = stack.enter_context(
                        Client(scheduler, timeout="20s")  # type: ignore[no-untyped-call]
                    )
                    where = f"scheduler {scheduler}"
            else:
                where = f"scheduler {client.scheduler.address}"
            results.update(_run_on(client, pending, spec, keep, cache, bar, computed, on_submitted))
    rows = []
    for run, key in zip(spec.runs, keys, strict=True):
        row = dict(results[key])
        row.pop("series", None)
        rows.append(
            {
                "run": run.index,
                "run_key": key,
                **run.axis_values(),
                **row,
                "cached": key in from_cache,
            }
        )
    return SweepOutcome(
        rows=rows,
        computed=len(computed),
        cached=len(from_cache),
        failed=sum(1 for r in results.values() if r.get("status") == "failed"),
        elapsed=time.monotonic() - started,
        where=where,
        keys_computed=computed,
    )


def _run_on(
    client: Any,
    pending: dict[str, RunSpec],
    spec: SweepSpec,
    keep: bool,
    cache: ResultCache,
    bar: Progress,
    computed: list[str],
    on_submitted: Callable[[Any, list[Any]], None] | None,
) -> dict[str, dict[str, Any]]:
    from distributed import as_completed

    futures = {}
    for key, run in pending.items():
        future = client.submit(
            execute,
            run,
            spec.control_period,
            spec.max_share,
            keep,
            key=f"tirebench-sweep-{key}",
            pure=False,
        )
        futures[future] = key
    if on_submitted is not None:
        on_submitted(client, list(futures))
    out: dict[str, dict[str, Any]] = {}
    for future in as_completed(list(futures)):  # type: ignore[no-untyped-call]
        key = futures[future]
        try:
            row = future.result()
        except Exception as error:  # the task was lost with its workers too often (KilledWorker)
            row = {
                "status": "failed",
                "feasible": None,
                "tightest_margin": math.nan,
                "reason": f"not run: {type(error).__name__}: {str(error).splitlines()[0]}",
            }
            out[key] = row
            bar.update(True)
            continue
        finally:
            future.release()
        cache.put(key, row)
        out[key] = row
        computed.append(key)
        bar.update(row["status"] == "failed")
    return out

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
``distributed`` is imported only where a cluster is used: ``tirebench sweep --serial``
runs without it.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Sized
from contextlib import AbstractContextManager, ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, TextIO

from tirebench_bringup.sweep.cache import ResultCache, run_key
from tirebench_bringup.sweep.rows import Row
from tirebench_bringup.sweep.runs import execute
from tirebench_bringup.sweep.spec import RunSpec, SweepSpec


class TaskFuture(Protocol):
    """What the engine uses of a ``distributed.Future``: one run's row."""

    def result(self) -> Row: ...

    def release(self) -> None: ...


class SchedulerHandle(Protocol):
    """What the engine reads of a client's scheduler: its address, for the summary."""

    address: str


class TaskClient(Protocol):
    """What the engine uses of a ``distributed.Client``."""

    @property
    def scheduler(self) -> SchedulerHandle: ...

    def submit(
        self, func: Callable[..., Row], /, *args: object, key: str, pure: bool
    ) -> TaskFuture: ...


class Cluster(AbstractContextManager["Cluster"], Protocol):
    """What the engine uses of a ``distributed.LocalCluster``: its workers, counted."""

    @property
    def workers(self) -> Sized: ...


@dataclass
class SweepOutcome:
    """What one invocation did: every row (in run order), and how many ran here."""

    rows: list[Row]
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
    the cluster's start-up apart from its runs; a sweep need not call it.

    The imports are this module's own: a worker that unpickles this function imports this
    module, and with it :mod:`.runs`, which imports everything a run executes (the verdict,
    the closed loop, the controllers, the trajectory's feasibility check, start and maneuvers).
    """


def local_cluster(workers: int | None = None, dashboard: bool = False) -> Cluster:
    """``distributed.LocalCluster`` on 127.0.0.1, processes, one thread per worker."""
    from distributed import LocalCluster  # noqa: PLC0415 — a serial sweep runs without Dask

    return LocalCluster(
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
    client: TaskClient | None = None,
    workers: int | None = None,
    dashboard: bool = False,
    keep_series: bool | None = None,
    progress: TextIO | None = None,
    on_submitted: Callable[[TaskClient, list[TaskFuture]], None] | None = None,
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
    results: dict[str, Row] = {}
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
                client, where = _connect(stack, scheduler, workers, dashboard)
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


def _connect(
    stack: ExitStack, scheduler: str | None, workers: int | None, dashboard: bool
) -> tuple[TaskClient, str]:
    """A client of a new local cluster, or of the scheduler at ``scheduler``, closed with
    ``stack``; and where the runs go, for the summary."""
    from distributed import Client  # noqa: PLC0415 — a serial sweep runs without Dask

    if scheduler is None:
        cluster = stack.enter_context(local_cluster(workers, dashboard))
        client: TaskClient = stack.enter_context(Client(cluster))
        return client, f"local cluster of {len(cluster.workers)} workers"
    client = stack.enter_context(Client(scheduler, timeout="20s"))
    return client, f"scheduler {scheduler}"


def _run_on(
    client: TaskClient,
    pending: dict[str, RunSpec],
    spec: SweepSpec,
    keep: bool,
    cache: ResultCache,
    bar: Progress,
    computed: list[str],
    on_submitted: Callable[[TaskClient, list[TaskFuture]], None] | None,
) -> dict[str, Row]:
    from distributed import as_completed  # noqa: PLC0415 — a serial sweep runs without Dask

    futures: dict[TaskFuture, str] = {}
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
    out: dict[str, Row] = {}
    for future in as_completed(list(futures)):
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

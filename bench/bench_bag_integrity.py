"""Benchmark of bag integrity (issue 15): prints one JSON document.

Three parts:

``verify``
    The cost of checking every checksum: a 60 s, 1 kHz bag (300 000 messages,
    as ``bench_analysis.py`` writes it) loaded with ``load_bag`` (best of
    ``--repeat``), next to — in the same run — the bare ``zlib.crc32`` of every
    chunk's uncompressed records and of the data section, which is what the
    verification adds to a load.
``corpus``
    The full fault corpus of ``tools/bag_fault_corpus.py`` (``--truncations``
    offsets, 1/20/200 bit flips with ``--seeds`` seeds each, index flips,
    metadata, mixed runs, empty files, and ``--aimed`` one-bit flips aimed at
    each kind of record: chunk data and headers, message index, metadata
    records and their length prefixes, Data End, header, summary schemas,
    channels, statistics, chunk and metadata indexes, summary offsets, footer,
    in-chunk schemas and channels of an uncompressed copy, metadata.yaml) of a
    bag with the recorder's run and counts records, run through loader, analyze,
    info, recover, recover --in-place, replay's reader and planner and fit's
    reader: outcome counts per tool and every case that failed (goal: none).
``replay_stop``
    ``tirebench replay --clock sim`` of a bag with a 1000 s pause, SIGINT at
    ``--stops`` random moments: time from the signal to the process's exit
    (goal < 0.5 s).

Run (after ``source tools/env.sh``): ``python bench/bench_bag_integrity.py``
(``--quick`` for a smaller corpus; ``--parts verify corpus replay_stop``).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import random
import signal
import subprocess
import sys
import tempfile
import time
import warnings
import zlib
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _module(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def verify_part(directory: Path, repeat: int) -> dict:
    from mcap.stream_reader import StreamReader

    from tirebench_bag import load_bag
    from tirebench_bag.reader import decompress

    analysis_bench = _module("bench_analysis", ROOT / "bench" / "bench_analysis.py")
    bag = directory / "sixty"
    messages = analysis_bench.write_bag(bag, 60_000)
    path = next(bag.glob("*.mcap"))
    loads = []
    for _ in range(repeat):
        started = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = load_bag(bag)
        loads.append(time.perf_counter() - started)
    assert loaded.message_count == messages and not loaded.damage
    data = path.read_bytes()
    chunks = []
    with open(path, "rb") as stream:
        for record in StreamReader(stream, emit_chunks=True).records:
            if type(record).__name__ == "Chunk":
                chunks.append(decompress(record.compression, record.data, record.uncompressed_size))
    crcs = []
    for _ in range(repeat):
        started = time.perf_counter()
        for chunk in chunks:
            zlib.crc32(chunk)
        zlib.crc32(data)
        crcs.append(time.perf_counter() - started)
    return {
        "messages": messages,
        "file_bytes": len(data),
        "chunks": len(chunks),
        "load_s": round(min(loads), 4),
        "crc_work_s": round(min(crcs), 4),
        "crc_share_of_load": round(min(crcs) / min(loads), 4),
        "data_crc": loaded.files[0].data_crc,
        "summary_crc": loaded.files[0].summary_crc,
    }


def corpus_part(directory: Path, truncations: int, seeds: int, aimed: int) -> dict:
    corpus = _module("bag_fault_corpus", ROOT / "tools" / "bag_fault_corpus.py")
    conftest = _module("bringup_conftest", ROOT / "tests" / "tirebench_bringup" / "conftest.py")
    directory.mkdir(parents=True)
    maneuvers = directory / "short.yaml"
    maneuvers.write_text(conftest.SHORT_MANEUVERS)
    run = conftest._offline_run("backstepping", maneuvers)  # noqa: SLF001
    bags = {}
    for name, compression in (("first", "lz4"), ("uncompressed", "none")):
        # The recorder's records: the run first, the reception counts at the end.
        bags[name] = conftest.write_closed_loop_bag(
            run,
            directory / name,
            "backstepping",
            run_id="0123456789abcdef",
            counts=True,
            chunk_size=8000,
            compression=compression,
        )
    first = bags["first"]
    second = conftest.write_closed_loop_bag(
        conftest._offline_run("pi", maneuvers),
        directory / "second",
        "pi",  # noqa: SLF001
        run_id="fedcba9876543210",
        chunk_size=8000,
    )
    started = time.perf_counter()
    cases = corpus.generate(
        first,
        directory / "cases",
        other=second,
        truncations=truncations,
        seeds=seeds,
        index_flips=seeds,
        aimed=aimed,
        uncompressed=bags["uncompressed"],
    )
    outcomes = corpus.run_corpus(cases, first, directory / "work")
    elapsed = time.perf_counter() - started
    table: dict[str, dict[str, int]] = {}
    for (tool, result), count in sorted(Counter((o.tool, o.result) for o in outcomes).items()):
        table.setdefault(tool, {})[result] = count
    failures = [f"{o.case} / {o.tool}: {o.detail[:300]}" for o in outcomes if o.result == "FAIL"]
    return {
        "cases": len(cases),
        "kinds": dict(Counter(c.kind for c in cases)),
        "aimed_at": dict(Counter(c.name.split("_seed")[0] for c in cases if c.kind == "aimed")),
        "seconds": round(elapsed, 1),
        "outcomes": table,
        "failures": failures,
        "goal_met": not failures,
    }


def replay_stop_part(directory: Path, stops: int, seed: int) -> dict:
    from tirebench_bringup.ros_environment import claim_domain_id, ros_environment

    directory.mkdir(parents=True)
    tests = _module(
        "replay_robustness", ROOT / "tests" / "tirebench_bringup" / "test_replay_robustness.py"
    )
    conftest = _module("bringup_conftest", ROOT / "tests" / "tirebench_bringup" / "conftest.py")
    stream = conftest._load_stream_module()  # noqa: SLF001
    bag = tests.bag_with_diagnostics(
        directory / "pause", conftest.stream_messages(stream, 600), gap_after=300, gap_s=1000.0
    )
    claim = claim_domain_id()
    env = ros_environment(claim.domain_id, os.environ)
    rng = random.Random(seed)
    latencies = []
    try:
        for _ in range(stops):
            process = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "tirebench_bringup.cli",
                    "replay",
                    str(bag),
                    "--clock",
                    "sim",
                    "--rate",
                    "0.5",
                ],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
            time.sleep(rng.uniform(0.0, 4.0))  # start-up, pacing (0.6 s), then the pause
            sent = time.monotonic()
            os.killpg(process.pid, signal.SIGINT)
            try:
                process.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
                latencies.append(float("inf"))
                continue
            latencies.append(time.monotonic() - sent)
    finally:
        claim.release()
    latencies.sort()
    return {
        "stops": stops,
        "p50_s": round(latencies[len(latencies) // 2], 3),
        "max_s": round(latencies[-1], 3),
        "all_s": [round(x, 3) for x in latencies],
        "goal_s": 0.5,
        "goal_met": latencies[-1] < 0.5,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--parts", nargs="+", default=["verify", "corpus", "replay_stop"])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--truncations", type=int, default=200)
    parser.add_argument("--seeds", type=int, default=30)
    parser.add_argument("--aimed", type=int, default=12, help="one-flip cases per record kind")
    parser.add_argument("--stops", type=int, default=12)
    parser.add_argument("--seed", type=int, default=15)
    parser.add_argument(
        "--quick", action="store_true", help="a corpus of 50 truncations and 10 seeds"
    )
    args = parser.parse_args()
    if args.quick:
        args.truncations, args.seeds, args.stops, args.aimed = 50, 10, 5, 3
    result = {
        "benchmark": "bag_integrity",
        "machine": platform.platform(),
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg(),
    }
    with tempfile.TemporaryDirectory() as scratch:
        directory = Path(scratch)
        if "verify" in args.parts:
            result["verify"] = verify_part(directory / "verify", args.repeat)
        if "corpus" in args.parts:
            result["corpus"] = corpus_part(
                directory / "corpus", args.truncations, args.seeds, args.aimed
            )
        if "replay_stop" in args.parts:
            result["replay_stop"] = replay_stop_part(directory / "replay", args.stops, args.seed)
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

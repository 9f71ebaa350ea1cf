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
- ``empty``: a 0-byte ``.mcap`` file, a directory with one;
- ``aimed``: one bit flipped in one kind of record — chunk data and headers, message index,
  tirebench metadata records and their length prefixes, the rosbag2 record, Data End, header,
  the summary's schemas, channels, statistics, chunk and metadata indexes and offsets, the
  footer, ``metadata.yaml``; with ``uncompressed`` (a bag with uncompressed chunks) also the
  schemas and channels inside chunks (:mod:`bag_fault_targets`), ``aimed`` seeds per kind.

The same seed gives the same corpus.  ``python tools/bag_fault_corpus.py
BAG OUT [--other BAG2]`` writes it and prints a JSON listing;
``tests/tirebench_bringup/test_bag_faults.py`` runs a reduced corpus through
every reader, ``bench/bench_bag_integrity.py`` the full one.  Running the cases through the
tools is :mod:`bag_fault_run` (its names are this module's too).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import random
import shutil
import struct
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from types import ModuleType

MAGIC = b"\x89MCAP0\r\n"


def _sibling(name: str) -> ModuleType:
    """A module of this directory (tools/ is no package), loaded once."""
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # its dataclasses look their module up
        spec.loader.exec_module(module)
    return sys.modules[name]


_run = _sibling("bag_fault_run")
Outcome = _run.Outcome
compare_with_intact = _run.compare_with_intact
run_corpus = _run.run_corpus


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


def generate_aimed(
    bag: Path, out: Path, seeds: int, *, seed: int = 20261216, uncompressed: Path | None = None
) -> list[Case]:
    """Only the ``aimed`` cases (module docstring), ``seeds`` per record kind, under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    targets = _sibling("bag_fault_targets")
    cases: list[Case] = targets.aimed_cases(bag, out, seeds, seed, _copy_bag, Case)
    if uncompressed is not None:
        cases += [
            c
            for c in targets.aimed_cases(uncompressed, out, seeds, seed, _copy_bag, Case, "_raw")
            if "_chunk_schema_" in c.name or "_chunk_channel_" in c.name
        ]
    return cases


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
    aimed: int = 0,
    uncompressed: Path | None = None,
) -> list[Case]:
    """Write the corpus (module docstring) under ``out`` (must not exist); returns its cases.

    ``aimed``: cases per record kind of :mod:`bag_fault_targets`; ``uncompressed``: a bag of
    the same run written with uncompressed chunks, whose in-chunk schemas and channels are
    aimed at too.
    """
    rng = random.Random(seed)
    out.mkdir(parents=True)
    cases: list[Case] = (
        generate_aimed(bag, out, aimed, seed=seed, uncompressed=uncompressed) if aimed else []
    )
    data = _mcap(bag).read_bytes()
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="an intact bag directory with one .mcap file")
    parser.add_argument("out", type=Path, help="output directory (must not exist)")
    parser.add_argument("--other", type=Path, help="a bag of another run (mixed-run cases)")
    parser.add_argument("--seed", type=int, default=20261216)
    parser.add_argument("--aimed", type=int, default=10, help="aimed cases per record kind")
    args = parser.parse_args(argv)
    cases = generate(args.bag, args.out, other=args.other, seed=args.seed, aimed=args.aimed)
    print(json.dumps([asdict(c) for c in cases], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

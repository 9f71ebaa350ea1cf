"""``tirebench recover BAG``: rewrite a bag that was cut short as a complete bag.

A recorder killed with SIGKILL leaves MCAP files without summary and no
``metadata.yaml``; rosbag2's indexed readers, ``rosbags`` and ``mcap``'s
``make_reader`` then read nothing.  This command keeps every message of every
complete chunk that passes its CRC — past damaged chunks to every later
intact one — and writes them into a complete bag (summary, indexes,
``rosbag2`` record, ``metadata.yaml``) — by default next to the original as
``<BAG>_recovered``, or in place with ``--in-place`` (refused when the result
would hold fewer messages than the input's intact chunks; the original
directory is always kept, at ``<BAG>.original`` or the next free
``<BAG>.original-N``, which is printed).  The new bag is read back and
compared with what was written before anything is reported or replaced, and
a killed recovery leaves no scratch directory.  See
:mod:`tirebench_bag.recovery`.

Exit status: 0 recovered (what was lost is printed as warnings and stored in
the new bag); 2 bad input: no bag, nothing recoverable (e.g. a 0-byte file),
an output that exists, a refused in-place recovery, a new bag that does not
read back as written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tirebench_bag import COMPRESSIONS, BagError, recover_bag
from tirebench_model.cli_flags import DEPRECATED_OUT, add_out_option


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tirebench recover", description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="bag directory (or .mcap file) to recover")
    add_out_option(
        parser,
        type=Path,
        help="new bag directory (default: <bag>_recovered)",
        deprecated=DEPRECATED_OUT,
    )
    parser.add_argument(
        "--in-place", action="store_true", help="replace the bag's files by the recovered ones"
    )
    parser.add_argument("--compression", choices=COMPRESSIONS, default="lz4")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result = recover_bag(
            args.bag, args.out, in_place=args.in_place, compression=args.compression
        )
    except (BagError, OSError) as error:
        print(f"tirebench recover: {' '.join(str(error).split())}", file=sys.stderr)
        return 2
    print(result.describe())
    for warning in result.warnings:
        print(f"tirebench recover: warning: {' '.join(warning.split())}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The property suites with random seeds and more examples than the suite's fixed ones.

The suite runs every ``tests/**/test_*_properties.py`` derandomized (the same examples each
time, all of them together well under 2 minutes: ``tests/property_settings.py``).  This runner
gives them new inputs: ``--rounds`` rounds, each with a fresh random seed (``--seed`` for the
first), ``--scale`` times the suite's examples, until ``--minutes`` have passed.  Every round
prints its seed; a failing round prints the command that reproduces it, and the exit status is
1 if any round failed (2 for bad arguments).

Run (after ``source tools/env.sh``; each round is a pytest run of every property suite)::

    python tools/property_soak.py                      # 3 rounds, 10 x the examples
    python tools/property_soak.py --rounds 20 --scale 50 --minutes 60
    python tools/property_soak.py -k bag_reader        # one suite (pytest's -k)
"""

from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def property_suites() -> list[Path]:
    """Every property suite of the tests, in a stable order."""
    return sorted((ROOT / "tests").rglob("test_*_properties.py"))


def pytest_command(suites: list[Path], seed: int, keyword: str | None) -> list[str]:
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"]
    command += [f"--hypothesis-seed={seed}", *(str(s.relative_to(ROOT)) for s in suites)]
    return command + (["-k", keyword] if keyword else [])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="property_soak", description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=3, help="rounds, each a new seed")
    parser.add_argument("--scale", type=int, default=10, help="times the suite's examples")
    parser.add_argument("--minutes", type=float, default=30.0, help="no new round after this")
    parser.add_argument("--seed", type=int, help="the first round's seed (default: random)")
    parser.add_argument("-k", dest="keyword", help="only the tests pytest's -k selects")
    args = parser.parse_args(argv)
    for name in ("rounds", "scale"):
        if getattr(args, name) < 1:
            print(
                f"property_soak: --{name} must be >= 1, got {getattr(args, name)}", file=sys.stderr
            )
            return 2
    if not args.minutes > 0:
        print(f"property_soak: --minutes must be > 0, got {args.minutes}", file=sys.stderr)
        return 2
    suites = property_suites()
    environment = {
        **os.environ,
        "TIREBENCH_PROPERTY_SEEDS": "random",
        "TIREBENCH_PROPERTY_SCALE": str(args.scale),
    }
    seeds = random.SystemRandom()
    deadline = time.monotonic() + 60.0 * args.minutes
    failed: list[int] = []
    for number in range(args.rounds):
        if time.monotonic() > deadline:
            print(f"property_soak: {args.minutes:g} min passed after {number} rounds")
            break
        seed = args.seed if number == 0 and args.seed is not None else seeds.randrange(2**32)
        command = pytest_command(suites, seed, args.keyword)
        print(f"round {number + 1}: seed {seed}, {args.scale} x the examples", flush=True)
        began = time.monotonic()
        code = subprocess.call(command, cwd=ROOT, env=environment)
        print(f"round {number + 1}: exit {code} in {time.monotonic() - began:.0f} s", flush=True)
        if code:
            failed.append(seed)
            print(
                "reproduce: TIREBENCH_PROPERTY_SEEDS=random "
                f"TIREBENCH_PROPERTY_SCALE={args.scale} python {' '.join(command[1:])}"
            )
    print(f"property_soak: {len(failed)} failing seeds" + (f": {failed}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

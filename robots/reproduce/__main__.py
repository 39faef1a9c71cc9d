"""``python -m robots.reproduce NAME [--seed S] [--quick] [--out DIR]`` (see the package)."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from robots.reproduce import DEFAULT_OUT, EXPERIMENTS, run
from robots.reproduce.base import CROWDS, format_table


def main(argv: Sequence[str] | None = None, *, prog: str = "python -m robots.reproduce") -> int:
    parser = argparse.ArgumentParser(
        prog=prog, description="Reproduce a figure or table of the seed papers."
    )
    parser.add_argument("name", choices=[*EXPERIMENTS, "all"], help="the experiment")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="small sizes, seconds")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory")
    parser.add_argument(
        "--crowd",
        choices=CROWDS,
        default="calibrated",
        help="the simulated people: calibrated from the papers, or a harsher mix "
        "(written under OUT/harsh/)",
    )
    args = parser.parse_args(argv)
    names = list(EXPERIMENTS) if args.name == "all" else [args.name]
    for name in names:
        start = time.perf_counter()
        outcome = run(
            name,
            seed=args.seed,
            quick=args.quick,
            out_dir=args.out,
            crowd=args.crowd,
            progress=lambda message: print(f"... {message}", file=sys.stderr, flush=True),
        )
        print(format_table(outcome))
        for line in outcome.assumptions:
            print(f"  assumed: {line}")
        print(f"  wrote: {', '.join(outcome.files)} ({time.perf_counter() - start:.1f} s)\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

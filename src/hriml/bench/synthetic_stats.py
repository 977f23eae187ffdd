"""Statistics of the synthetic INHARD-like generator next to its data (``data/synthetic/``).

    hriml-bench synthetic-stats --out data/synthetic --seed 0

Generates the default data set and writes its statistics (:func:`hriml.data.synthetic.write_statistics`):
``stats.md``, ``segment_lengths.csv``, ``wrist_speed.csv``, ``task_durations.csv`` and ``subjects.csv``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence

from hriml.data.synthetic import write_statistics

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> None:
    """``hriml-bench synthetic-stats``: write the statistics of the default synthetic data set to ``--out``."""
    p = argparse.ArgumentParser(prog="hriml-bench synthetic-stats", description=__doc__.split("\n")[0])
    p.add_argument("--out", default="data/synthetic", help="folder for stats.md and the CSV files")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    write_statistics(args.out, seed=args.seed)
    print(f"wrote statistics of the default synthetic data set to {args.out} in {time.perf_counter() - t0:.1f} s")

"""Time of the QTC state chains of each variant, 10,000 steps each (``hriml.qsr.qtc.qtc_states``).

    OMP_NUM_THREADS=1 hriml-bench qtc --repeats 50          # -> experiments/qtc/timing.{csv,md}
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

from hriml.qsr.qtc import VARIANTS, qtc_states

__all__ = ["bench", "main"]


def bench(steps: int = 10_000, repeats: int = 20, seed: int = 0) -> list[dict]:
    """Median and best wall time of :func:`qtc_states` (validate + collapse on) per variant.

    Two random walks with 5 cm steps, l following k at 0.5 to 2 m (so ``"qtcbc"`` switches), ``steps`` frames.
    """
    rng = np.random.default_rng(seed)
    a = np.cumsum(rng.normal(0.0, 0.05, (steps, 2)), axis=0)
    b = a + np.cumsum(rng.normal(0.0, 0.05, (steps, 2)), axis=0) * 0.3 + np.array([1.0, 0.0])
    results = []
    for variant in VARIANTS:
        qtc_states(a, b, variant)  # warm-up
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            chain = qtc_states(a, b, variant)
            times.append(time.perf_counter() - start)
        results.append(
            {
                "variant": variant,
                "steps": steps,
                "states_out": len(chain),
                "inserted": int(chain.inserted.sum()),
                "median_ms": float(np.median(times) * 1e3),
                "min_ms": float(np.min(times) * 1e3),
            }
        )
    return results


def _write_bench(results: list[dict], out_dir: Path) -> None:
    """``timing.csv`` (ms to 3 decimals) and ``timing.md`` (with the 50 ms target) in ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    cols = ["variant", "steps", "states_out", "inserted", "median_ms", "min_ms"]
    with open(out_dir / "timing.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=cols)
        writer.writeheader()
        for r in results:
            writer.writerow({c: (f"{r[c]:.3f}" if c.endswith("_ms") else r[c]) for c in cols})
    lines = [
        "| variant | frames | states out | inserted | median ms | best ms | under 50 ms |",
        "| --- | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for r in results:
        ok = "yes" if r["median_ms"] < 50 else "no"
        lines.append(
            f"| {r['variant']} | {r['steps']} | {r['states_out']} | {r['inserted']} | {r['median_ms']:.2f} "
            f"| {r['min_ms']:.2f} | {ok} |"
        )
    (out_dir / "timing.md").write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> None:
    """``hriml-bench qtc``: time the chains of each variant, write ``timing.{csv,md}`` and print one line each."""
    parser = argparse.ArgumentParser(prog="hriml-bench qtc", description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=10_000, help="frames per chain")
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--out", type=Path, default=Path("experiments/qtc"))
    args = parser.parse_args(argv)
    results = bench(args.steps, args.repeats)
    _write_bench(results, args.out)
    for r in results:
        print(f"{r['variant']:6s} {r['steps']} frames -> {r['states_out']} states: median {r['median_ms']:.2f} ms")


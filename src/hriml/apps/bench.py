"""``hriml-bench <what>``: every benchmark and table regenerator of :mod:`hriml.bench`, one subcommand each.

    hriml-bench --help                          # the subcommands, one line each
    hriml-bench forecast [--sweep multirun/<sweep>]  # eager PyTorch vs ONNX Runtime -> experiments/runtime/
    hriml-bench mpc --help                      # each subcommand's own options

Each subcommand hands the rest of the command line to its module's ``main(argv)``; a module is imported only
when its subcommand runs, so ``--help`` and every other subcommand stay fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

#: subcommand -> (module of hriml.bench whose ``main(argv)`` runs it, its line in ``hriml-bench --help``)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "forecast": ("forecast", "forecaster latency: eager PyTorch vs ONNX Runtime -> experiments/runtime/"),
    "cold-start": ("cold_start", "a fresh process: load an exported forecaster, --help times -> experiments/runtime/"),
    "replay": ("replay_speed", "simulation speed of a 60 s scenario on one core -> experiments/replay_speed/"),
    "mpc": ("mpc", "joint MPC (PANOC + ALM) solve time per step, vs OSQP -> experiments/mpc/"),
    "mpc-tracking": ("mpc_tracking", "joint MPC presets tracking a moving reference vs the offline bound (OSQP) "
                                     "-> experiments/mpc/"),
    "pose3d": ("pose3d", "multi-person perception per frame: CNN, association, tracker "
                         "-> experiments/pose3d_runtime/"),
    "humanoid": ("humanoid_table2", "seed 001 Table 2: humanoid arm angles vs landmark sources "
                                    "-> experiments/humanoid/"),
    "multihuman": ("multihuman", "seed 002 multi-human tasks: safety rates, Table V -> experiments/multihuman/"),
    "tracker": ("tracker", "seed 002 Table III: identity switches of the skeleton tracker -> experiments/tracker/"),
    "people-tracking": ("people_tracking", "seed 003 people tracker: MOTA / MOTP / IDS "
                                           "-> experiments/people_tracking/"),
    "qtc": ("qtc", "time of 10,000-step QTC_B / QTC_C / QTC_BC chains -> experiments/qtc/"),
    "pose3d-reevaluate": ("pose3d_reevaluate", "re-evaluate a finished hriml-train task=pose3d run in place"),
    "synthetic-stats": ("synthetic_stats", "statistics of the synthetic motion generator -> data/synthetic/"),
    "pose3d-association": ("pose3d_association", "seed 002 Algorithm 1: depth priority vs PAF order on ground-truth "
                                                  "and CNN maps -> experiments/pose3d/"),
    "onnx-speed": ("onnx_speed", "the chosen forecaster on ORT, a graph per idea of issue 16 -> experiments/runtime/"),
    "passby-real": ("passby_real", "seed 003 pass-by HMMs on real people (ETH / UCY), held-out scenes "
                                   "-> experiments/passby_real/"),
}


def run(what: str, argv: list[str]) -> int:
    """``hriml.bench.<module>.main(argv)`` of subcommand ``what``. The module is imported here, when its subcommand
    runs (torch, ONNX Runtime, the simulations), so ``--help`` and every other subcommand stay fast."""
    module = importlib.import_module(f"hriml.bench.{SUBCOMMANDS[what][0]}")
    return int(module.main(argv) or 0)


def _parser() -> argparse.ArgumentParser:
    """The top-level parser: only for ``--help`` (every subcommand on one line) and refusing an unknown one."""
    width = max(len(name) for name in SUBCOMMANDS) + 2
    listing = "\n".join(f"  {name:<{width}}{line}" for name, (_, line) in SUBCOMMANDS.items())
    ap = argparse.ArgumentParser(
        prog="hriml-bench", usage="hriml-bench [-h] <what> [options of <what>]",
        description="Every benchmark and table regenerator (hriml.bench), one subcommand each.",
        epilog=f"subcommands:\n{listing}\n\nhriml-bench <what> --help: the options of that subcommand",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", metavar="<what>", choices=list(SUBCOMMANDS), help="the benchmark or table to run")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``hriml-bench <what> [options]``; returns the subcommand's exit status."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] not in SUBCOMMANDS:
        _parser().parse_args(args)  # prints the help, or an error naming the subcommands, and exits
        return 2
    return run(args[0], args[1:])


if __name__ == "__main__":
    sys.exit(main())

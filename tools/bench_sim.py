"""Simulation speed of every task: wall time per control step, real-time factor, reset time.

Single process. Per task and gripper mode (``floating``; ``iiwa`` when the task supports it), the
environment is reset and stepped ``--steps`` times with a small random action; a mode that is not
available is listed with the reason instead. Logic: :mod:`dirigid_suite.experiments.sim_speed`.

    python tools/bench_sim.py --out results/bench [--steps N] [--seed S] [--grippers floating iiwa] [--quiet]

Real-time factor = control period / wall time per control step. Goals for the record: rope >= 20x
real time, cloth >= 1x. Writes ``bench_sim.json``.
"""

from __future__ import annotations

import os
import pathlib
import sys

# One BLAS thread (as in bench_models): the task's observations use small products, and on a
# shared machine a woken second BLAS thread measures the scheduler rather than the simulation.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from dirigid_suite.experiments.command_line import positive_int, run_tool, tool_parser  # noqa: E402
from dirigid_suite.experiments.sim_speed import GRIPPER_MODES, bench_sim, bench_sim_table  # noqa: E402


def main(argv=None) -> int:
    parser = tool_parser(__doc__)
    parser.add_argument("--steps", type=positive_int, default=200, help="timed control steps per task (default 200)")
    parser.add_argument("--grippers", nargs="+", choices=GRIPPER_MODES, default=list(GRIPPER_MODES))
    args = parser.parse_args(argv)
    return run_tool(args, lambda: bench_sim(args.out, args.steps, args.seed, args.grippers), bench_sim_table,
                    str(pathlib.Path(args.out) / "bench_sim.json"))


if __name__ == "__main__":
    sys.exit(main())

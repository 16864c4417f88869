"""Time the deformation models against the simulator (the paper's Table II).

Median wall time of each model call (directional rigidity with and without obstacle projection,
diminishing rigidity; one command and a batch of 64) against one MuJoCo control step, at two states
of each task, interleaved call by call. What is timed and how:
:mod:`dirigid_suite.experiments.bench_models`.

    python tools/bench_models.py --out results/bench [--reps N] [--seed S] [--tasks DOMAIN.TASK ...] [--quiet]

Writes ``bench_models.json``.
"""

from __future__ import annotations

import os
import pathlib
import sys

# One BLAS thread unless the caller asks otherwise: these products are far too small to gain from
# threads, and on a loaded machine waking a second BLAS thread cost up to 30 ms per call (both in
# the models and in the task's observations), which would measure the scheduler, not the code.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import dirigid_suite  # noqa: E402
from dirigid_suite.experiments.bench_models import bench_models, bench_models_table  # noqa: E402
from dirigid_suite.experiments.command_line import positive_int, run_tool, tool_parser  # noqa: E402


def main(argv=None) -> int:
    parser = tool_parser(__doc__)
    parser.add_argument("--reps", type=positive_int, default=100, help="timed repetitions per state (default 100)")
    parser.add_argument("--tasks", nargs="+", default=None, metavar="DOMAIN.TASK",
                        choices=[f"{d}.{t}" for d, t in dirigid_suite.ALL_TASKS],
                        help="a subset of the tasks (default: all)")
    args = parser.parse_args(argv)
    return run_tool(args, lambda: bench_models(args.out, args.tasks, args.reps, args.seed), bench_models_table,
                    str(pathlib.Path(args.out) / "bench_models.json"))


if __name__ == "__main__":
    sys.exit(main())

"""Controller time per call (the paper's Table I).

For each of the four control tasks, one benchmark rollout of ``--states`` observations is recorded
and ``benchmark``, ``benchmark_dense`` (its step-set solve by the dense interior-point method
instead of a fresh Clarabel problem), ``dirigid`` (Gauss-Newton), ``dirigid_ipopt``, ``dirigid_cone``
(the paper's cone-only constraints), ``dirigid_clarabel`` (the subproblems solved by Clarabel instead
of the dense interior-point method), ``dirigid_python_loop`` (the Gauss-Newton loop run from Python
on the CasADi residual) and ``dirigid_pgd`` are timed on every one of them, interleaved call by
call, next to the paper's values (34-236 ms per call for its method on a desktop i7). How:
:mod:`dirigid_suite.experiments.timing`.

    python tools/bench_controllers.py --out results/bench_controllers [--states N] [--seed S] [--quick]
        [--tasks rope.wrapping_cylinder,cloth.passing_single_pole] [--closed-loop-steps N]
        [--closed-loop-seeds N] [--quiet]

A closed loop is chaotic, so one seed's own episode is one trajectory: ``--closed-loop-seeds`` times
each controller's own episodes from that many seeds, their calls pooled (the JSON keeps each seed's
mean).

Writes ``bench_controllers.json`` and ``bench_controllers.png``.
"""

from __future__ import annotations

import os
import sys

# One BLAS thread unless the caller asks otherwise: these products are far too small to gain from
# threads, and waking a second thread on a loaded machine measures the scheduler, not the code.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from dirigid_suite.experiments.command_line import positive_int, run_tool, tool_parser  # noqa: E402
from dirigid_suite.experiments.timing import (  # noqa: E402
    BENCH_STATES,
    QUICK_BENCH_STATES,
    bench_controllers,
    bench_table,
)


def main(argv=None) -> int:
    parser = tool_parser(__doc__)
    parser.add_argument("--states", type=positive_int, default=None, help=f"states per task (default {BENCH_STATES})")
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_BENCH_STATES} states per task")
    parser.add_argument("--tasks", default=None, help="comma-separated domain.task names (default: all four)")
    parser.add_argument("--closed-loop-steps", type=positive_int, default=None,
                        help="steps of each controller's own episode (default: the task's episode)")
    parser.add_argument("--closed-loop-seeds", type=positive_int, default=1,
                        help="own episodes per controller, from seeds --seed on (default 1)")
    args = parser.parse_args(argv)
    tasks = tuple(args.tasks.split(",")) if args.tasks else None
    return run_tool(args, lambda: bench_controllers(args.out, args.quick, args.seed, args.states, tasks,
                                                    args.closed_loop_steps, args.closed_loop_seeds), bench_table,
                    f"{os.path.join(args.out, 'bench_controllers.json')} and bench_controllers.png")


if __name__ == "__main__":
    sys.exit(main())

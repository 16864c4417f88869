"""Wall time of one sweep on the local process pool and on a local Ray runtime, same machine, same run.

The sweep (``--controllers`` x ``--tasks`` x ``--seeds``, ``--steps`` each) runs with ``dirigid
compare``'s function on the local pool of ``--workers`` processes and as Ray tasks on a local Ray
runtime of ``--workers`` CPUs (Ray's start and shutdown timed apart), alternately, ``--repeats``
times each. Needs Ray (``pip install -e ".[ray]"``). What is timed and how:
:mod:`dirigid_suite.experiments.sweep_backends`. The defaults take about 3 minutes on 2 cores.

    python tools/sweep_backends.py --out results/sweep [--steps 300] [--workers 2] [--repeats 2] [--quiet]

Prints a table and writes ``sweep_backends.json`` (each run's comparison in ``local0/``, ``ray0/`` ...).
"""

from __future__ import annotations

import os
import pathlib
import sys

# One BLAS thread in the pool's workers as in Ray's (Ray sets it for its tasks): the same episodes,
# not two thread settings, are compared.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from dirigid_suite.experiments.command_line import positive_int, run_tool, tool_parser  # noqa: E402
from dirigid_suite.experiments.sweep_backends import sweep_backends, sweep_backends_table  # noqa: E402


def _names(text: str) -> list[str]:
    return [x.strip() for x in text.split(",") if x.strip()]


def main(argv=None) -> int:
    parser = tool_parser(__doc__, seed=False, out_default="sweep")
    parser.add_argument("--controllers", type=_names, default=["benchmark", "dirigid"], help="comma-separated")
    parser.add_argument("--tasks", type=_names, default=["rope.pull_turn", "rope.wrapping_cylinder"],
                        help="comma-separated domain.task ids")
    parser.add_argument("--seeds", type=lambda t: [int(x) for x in _names(t)], default=[0, 1, 2, 3],
                        help="comma-separated seeds")
    parser.add_argument("--steps", type=positive_int, default=300, help="control steps per episode")
    parser.add_argument("--workers", type=positive_int, default=2, help="pool processes, and the Ray runtime's CPUs")
    parser.add_argument("--repeats", type=positive_int, default=2, help="runs of each backend, alternately")
    args = parser.parse_args(argv)
    return run_tool(args, lambda: sweep_backends(args.out, args.controllers, args.tasks, args.seeds, args.steps,
                                                 args.workers, args.repeats),
                    sweep_backends_table, str(pathlib.Path(args.out) / "sweep_backends.json"))


if __name__ == "__main__":
    sys.exit(main())

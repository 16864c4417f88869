"""Model accuracy on the pull-turn tasks (the paper's Fig. 4 and 5).

The directional-rigidity model and the diminishing-rigidity benchmark scored at every step of the
scripted pull / turn / pull back against the simulated displacement; ``dirigid reproduce`` runs the
same. What is measured: :mod:`dirigid_suite.experiments.model_accuracy`.

    python tools/model_accuracy.py --out results/model_accuracy [--steps N] [--seed S] [--objects rope cloth]

Writes ``model_accuracy.json`` (per object and phase: mean RMS error of each model and their ratio,
plus the per-step series) and ``model_accuracy_rope.png``, ``model_accuracy_cloth.png``.
"""

from __future__ import annotations

import pathlib
import sys

from dirigid_suite.experiments.command_line import positive_int, run_tool, tool_parser
from dirigid_suite.experiments.model_accuracy import MODEL_TASKS, model_accuracy, model_accuracy_table

OBJECTS = {task.split(".")[0]: task for task in MODEL_TASKS}  # object kind -> its pull-turn task


def main(argv=None) -> int:
    parser = tool_parser(__doc__)
    parser.add_argument("--steps", type=positive_int, default=None, help="steps per object (default: the task's)")
    parser.add_argument("--objects", nargs="+", choices=list(OBJECTS), default=list(OBJECTS))
    args = parser.parse_args(argv)
    tasks = [OBJECTS[k] for k in args.objects]
    return run_tool(args, lambda: model_accuracy(args.out, tasks, args.steps, args.seed), model_accuracy_table,
                    f"{pathlib.Path(args.out) / 'model_accuracy.json'} and {len(tasks)} plot(s)")


if __name__ == "__main__":
    sys.exit(main())

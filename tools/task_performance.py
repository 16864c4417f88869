"""Controller task performance (the paper's Fig. 8 and 9).

Runs ``rope.matching_zig_path`` and ``cloth.covering_two_cylinders`` with the benchmark and with
dirigid: task error against time, whether and when the task's success threshold is reached, the
final errors and their ratio, and rendered start and end configurations of each run. Logic:
:mod:`dirigid_suite.experiments.task_performance`.

    python tools/task_performance.py --out results/task_performance [--seed S] [--quick] [--quiet]

Writes ``task_performance.json``, ``task_performance_rope.png`` and ``task_performance_cloth.png``
(error against time), ``task_performance_{rope,cloth}_frames.png`` (start and end per controller) and
the single frames under ``frames/``.
"""

from __future__ import annotations

import os
import sys

# Headless rendering; set before MuJoCo is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

from dirigid_suite.experiments.command_line import experiment_main  # noqa: E402
from dirigid_suite.experiments.task_performance import task_performance, task_performance_table  # noqa: E402


def main(argv=None) -> int:
    written = "task_performance.json and the task_performance_*.png figures"
    return experiment_main(argv, __doc__, task_performance, task_performance_table, written)


if __name__ == "__main__":
    sys.exit(main())

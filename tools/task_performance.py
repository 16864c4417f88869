"""Controller task performance (the paper's Fig. 8 and 9).

Runs ``rope.matching_zig_path`` and ``cloth.covering_two_cylinders`` with the benchmark and with
dirigid: task error against time, whether and when the task's success threshold is reached, the
final errors and their ratio, and rendered start and end configurations of each run.

    python tools/task_performance.py --out results/task_performance [--seed S] [--quick]

Writes ``task_performance.json``, ``task_performance_rope.png`` and ``task_performance_cloth.png``
(error against time), ``task_performance_{rope,cloth}_frames.png`` (start and end per controller) and
the single frames under ``frames/``.
"""

from __future__ import annotations

import argparse
import os
import sys

# Headless rendering; set before MuJoCo is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

from dirigid_suite import paper_experiments as pe  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help=f"{pe.QUICK_STEPS} steps per run (a smoke test)")
    args = parser.parse_args(argv)
    data = pe.task_performance(args.out, quick=args.quick, seed=args.seed)
    print(pe.task_performance_table(data))
    print(f"wrote {os.path.join(args.out, 'task_performance.json')} and the task_performance_*.png figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())

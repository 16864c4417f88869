"""Tracking error of the arms on the pull-turn tasks under the scripted command (``gripper="iiwa"``).

Per task and script phase: mean and max distance of each hand's grasp site from its target, the
rotation error, the IK and step times. What is measured: :mod:`dirigid_suite.experiments.arm_tracking`.

    python tools/arm_tracking.py --out results/arm_tracking [--seed S] [--steps N] [--quiet]

Writes ``arm_tracking.json`` and ``arm_tracking.png`` (tracking error against time).
"""

from __future__ import annotations

import sys

from dirigid_suite.experiments.arm_tracking import arm_tracking, arm_tracking_table
from dirigid_suite.experiments.command_line import positive_int, run_tool, tool_parser


def main(argv=None) -> int:
    parser = tool_parser(__doc__)
    parser.add_argument("--steps", type=positive_int, default=None, help="steps per episode (default: the task's)")
    args = parser.parse_args(argv)
    return run_tool(args, lambda: arm_tracking(args.out, args.seed, args.steps), arm_tracking_table,
                    f"arm_tracking.json and arm_tracking.png in {args.out}")


if __name__ == "__main__":
    sys.exit(main())

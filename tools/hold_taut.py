"""The hold experiment: is the object quasi-static when held taut against an obstacle, grippers still?

For ``rope.wrapping_cylinder`` and ``cloth.passing_single_pole``, seeds 0-4: drive the object taut
(``--driver pull``: both grippers at 1 mm per step toward the obstacle; or ``--driver benchmark``)
until gamma first exceeds gamma_s, then send zero commands for 100 steps. Prints per task and seed
gamma's range, the largest edge strain, the 95th-percentile vertex speed over the last 50 steps,
the deepest penetration and whether it tore; writes ``hold_taut.json`` and ``hold_taut.png``
(gamma, max edge strain and max vertex speed against time). Logic:
:mod:`dirigid_suite.experiments.hold_taut`.

    python tools/hold_taut.py --out results/hold [--seeds 0,1,2,3,4] [--driver pull|benchmark] [--quiet]
"""

from __future__ import annotations

import pathlib
import sys

from dirigid_suite.experiments import hold_taut
from dirigid_suite.experiments.command_line import run_tool, tool_parser


def main(argv=None) -> int:
    parser = tool_parser(__doc__, seed=False)
    parser.add_argument("--seeds", default="0,1,2,3,4", help="comma-separated seeds")
    parser.add_argument("--driver", choices=("pull", "benchmark"), default="pull")
    parser.add_argument("--gripper", choices=("floating", "iiwa"), default="floating")
    args = parser.parse_args(argv)
    seeds = tuple(int(s) for s in args.seeds.split(","))

    def call() -> dict:
        results = hold_taut.hold_experiment(seeds, gripper=args.gripper, driver=args.driver)
        return hold_taut.write_hold(pathlib.Path(args.out), results)

    return run_tool(args, call, hold_taut.hold_table, f"hold_taut.json and hold_taut.png in {args.out}")


if __name__ == "__main__":
    sys.exit(main())

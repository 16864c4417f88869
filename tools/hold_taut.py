"""The hold experiment: is the object quasi-static when held taut against an obstacle, grippers still?

For ``rope.wrapping_cylinder`` and ``cloth.passing_single_pole``, seeds 0-4: drive the object taut
(``--driver pull``: both grippers at 1 mm per step toward the obstacle; or ``--driver benchmark``)
until gamma first exceeds gamma_s, then send zero commands for 100 steps. Prints per task and seed
gamma's range, the largest edge strain, the 95th-percentile vertex speed over the last 50 steps,
the deepest penetration and whether it tore; writes ``hold_taut.json`` and ``hold_taut.png``
(gamma, max edge strain and max vertex speed against time).

    python tools/hold_taut.py --out results/hold [--seeds 0,1,2,3,4] [--driver pull|benchmark]
"""

from __future__ import annotations

import argparse
import pathlib
import sys

from dirigid_suite import hold_taut


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--seeds", default="0,1,2,3,4", help="comma-separated seeds")
    parser.add_argument("--driver", choices=("pull", "benchmark"), default="pull")
    parser.add_argument("--gripper", choices=("floating", "iiwa"), default="floating")
    args = parser.parse_args(argv)
    seeds = tuple(int(s) for s in args.seeds.split(","))
    results = hold_taut.hold_experiment(seeds, gripper=args.gripper, driver=args.driver,
                                        progress=lambda msg: print(msg, file=sys.stderr, flush=True))
    hold_taut.write_hold(pathlib.Path(args.out), results)
    print(hold_taut.hold_table(results))
    print(f"wrote hold_taut.json and hold_taut.png in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Stretching avoidance: the paper's Fig. 7, and the wider studies of whether it holds.

Default: ``rope.wrapping_cylinder`` (benchmark vs dirigid, s_s = 0.4) and ``cloth.passing_single_pole``
(benchmark vs dirigid with s_s = 0.4, 0.6, 0.8) with ``terminate_on_tear=False``, so that gamma is
followed past a tear, at the task's step bound and again at the authors' ``d_max = 0.002``.

    python tools/stretching.py --out results/stretching [--seed S] [--quick] [--quiet]

Writes ``stretching.json`` and ``stretching_rope.png``, ``stretching_cloth.png``,
``stretching_rope_dmax0.002.png``, ``stretching_cloth_dmax0.002.png``.

With ``--scenes extra`` (scenes of dirigid_suite/experiments/extra_scenes.py), ``--scenes acceptance``
(the four control tasks, seeds 0-9, benchmark / dirigid / dirigid cone-only) or ``--scenes robust``
(dirigid with each stretching-row gain or margin moved 25% either way): full episodes in worker
processes, ``episodes.jsonl`` (resumable) and ``summary.txt`` (the table and each acceptance line
judged: :mod:`dirigid_suite.experiments.stretching_verdicts`) in the output folder.

    python tools/stretching.py --scenes extra --out results/extra [--seeds 0,1,2,3,4] [--workers 2] [--quiet]

Logic: :mod:`dirigid_suite.experiments.stretching` (Fig. 7) and
:mod:`dirigid_suite.experiments.stretching_study`.
"""

from __future__ import annotations

import argparse
import sys

from dirigid_suite.experiments import stretching_study
from dirigid_suite.experiments.command_line import experiment_main, positive_int, run_tool, tool_parser
from dirigid_suite.experiments.stretching import stretching, stretching_table


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--scenes", choices=("paper", *stretching_study.STUDIES), default="paper")
    known, rest = parser.parse_known_args(argv)
    if known.scenes == "paper":
        written = "stretching.json and the stretching_*.png figures"
        return experiment_main(rest, __doc__, stretching, stretching_table, written)
    study = tool_parser(__doc__, seed=False)
    study.add_argument("--seeds", default=None, help="comma-separated seeds (default: the study's own)")
    study.add_argument("--workers", type=positive_int, default=2, help="worker processes")
    args = study.parse_args(rest)
    seeds = None if args.seeds is None else tuple(int(s) for s in args.seeds.split(","))
    return run_tool(args, lambda: stretching_study.study(known.scenes, args.out, seeds, args.workers),
                    stretching_study.study_report, f"episodes.jsonl and summary.txt in {args.out}")


if __name__ == "__main__":
    sys.exit(main())

"""Stretching avoidance (the paper's Fig. 7).

Runs ``rope.wrapping_cylinder`` (benchmark vs dirigid, s_s = 0.4) and ``cloth.passing_single_pole``
(benchmark vs dirigid with s_s = 0.4, 0.6, 0.8) with ``terminate_on_tear=False``, so that gamma is
followed past a tear, at the task's step bound and again at the authors' ``d_max = 0.002``.

    python tools/stretching.py --out results/stretching [--seed S] [--quick]

Writes ``stretching.json`` (per configuration, task and controller: max gamma, steps above gamma_s,
torn and the step it first tore, for dirigid the max gamma after the cone first activates, and the
per-step series) and ``stretching_rope.png``, ``stretching_cloth.png``,
``stretching_rope_dmax0.002.png``, ``stretching_cloth_dmax0.002.png``.
"""

from __future__ import annotations

import sys

from dirigid_suite import paper_experiments as pe


def main(argv=None) -> int:
    written = "stretching.json and the stretching_*.png figures"
    return pe.experiment_main(argv, __doc__, pe.stretching, pe.stretching_table, written)


if __name__ == "__main__":
    sys.exit(main())

"""Controller time per call (the paper's Table I).

For each of the four control tasks, records one benchmark rollout of ``--states`` observations, then
runs ``benchmark``, ``dirigid`` (Gauss-Newton), ``dirigid_ipopt`` (the IPOPT reference),
``dirigid_cone`` (Gauss-Newton without the stretching rows: the paper's cone-only constraints) and
``dirigid_pgd`` once over them untimed (every solver size built) and times a second pass: every
controller on every recorded observation, in order (each keeps its own warm start), the controllers'
order rotated state by state, so that all see the same states under the same machine load. Reports
the mean, median and p95 wall time per call, p95 over mean, the ratio of the mean to the
benchmark's, iterations and model evaluations per call, next to the paper's values (34-236 ms per
call for its method on a desktop i7). Logic: :mod:`dirigid_suite.paper_timing`.

    python tools/bench_controllers.py --out results/bench_controllers [--states N] [--seed S] [--quick]
        [--tasks rope.wrapping_cylinder,cloth.passing_single_pole]

Writes ``bench_controllers.json`` and ``bench_controllers.png``.
"""

from __future__ import annotations

import argparse
import os
import sys

# One BLAS thread unless the caller asks otherwise: these products are far too small to gain from
# threads, and waking a second thread on a loaded machine measures the scheduler, not the code.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from dirigid_suite import paper_experiments as pe  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--states", type=int, default=None, help=f"states per task (default {pe.BENCH_STATES})")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help=f"{pe.QUICK_BENCH_STATES} states per task")
    parser.add_argument("--tasks", default=None, help="comma-separated domain.task names (default: all four)")
    args = parser.parse_args(argv)
    tasks = tuple(args.tasks.split(",")) if args.tasks else None
    data = pe.bench_controllers(args.out, quick=args.quick, seed=args.seed, states=args.states, tasks=tasks)
    print(pe.bench_table(data))
    print(f"wrote {os.path.join(args.out, 'bench_controllers.json')} and bench_controllers.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())

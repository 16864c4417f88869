"""Recording overhead per control step: a rope task and a 20 x 20 cloth, with and without Rerun.

Goals: <= 1 ms for the rope, <= 3 ms for the 20 x 20 cloth. What is timed and how:
:mod:`dirigid_suite.experiments.bench_recording`.

    python tools/bench_recording.py --out bench/ [--steps 200] [--repeats 3] [--quiet]

Prints a table and writes ``bench_recording.json``.
"""

from __future__ import annotations

import os
import pathlib
import sys

# One BLAS thread (as in bench_sim): on a shared machine a woken second BLAS thread would measure the
# scheduler rather than the recording.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from dirigid_suite.experiments.bench_recording import bench_recording, bench_recording_table  # noqa: E402
from dirigid_suite.experiments.command_line import positive_int, run_tool, tool_parser  # noqa: E402


def main(argv=None) -> int:
    parser = tool_parser(__doc__, seed=False, out_default="bench")
    parser.add_argument("--steps", type=positive_int, default=200, help="control steps per run")
    parser.add_argument("--repeats", type=positive_int, default=3, help="plain and recorded runs per case")
    args = parser.parse_args(argv)
    return run_tool(args, lambda: bench_recording(args.out, args.steps, args.repeats), bench_recording_table,
                    str(pathlib.Path(args.out) / "bench_recording.json"))


if __name__ == "__main__":
    sys.exit(main())

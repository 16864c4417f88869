"""The paper's controller experiments (Fig. 7, 8, 9 and Table I) as functions that write JSON and PNGs.

- :func:`stretching` (Fig. 7): ``rope.wrapping_cylinder`` and ``cloth.passing_single_pole``, the
  benchmark against the new controller (on the cloth with ``s_s`` = 0.4, 0.6, 0.8), run past a tear,
  at the task's step bound and at the authors' ``d_max = 0.002``.
- :func:`task_performance` (Fig. 8, 9): ``rope.matching_zig_path`` and ``cloth.covering_two_cylinders``,
  task error against time, success, and rendered start and end configurations.
- :func:`bench_controllers` (Table I): time per controller call of ``benchmark``, ``dirigid`` and
  ``dirigid_pgd`` on the same recorded states of the four control tasks, interleaved call by call.

Each returns the dict it writes as JSON; ``quick=True`` runs a few steps only (tests). The scripts
``tools/stretching.py``, ``tools/task_performance.py`` and ``tools/bench_controllers.py`` call them.

This module is the public entry point: the code lives in :mod:`dirigid_suite.paper_stretching`,
:mod:`dirigid_suite.paper_task_performance`, :mod:`dirigid_suite.paper_timing` and the shared
pieces in :mod:`dirigid_suite.paper_common`, and every public name is re-exported here.

Step convention: ``metrics[k]`` of a run is the state after ``k + 1`` control steps, at time
``(k + 1) * dt``; "step n" below counts control steps done.
"""

from dirigid_suite.hold_taut import hold_table, hold_taut_experiment
from dirigid_suite.paper_common import (
    BENCHMARK,
    CONTROL_TASKS,
    PERF_TASKS,
    QUICK_STEPS,
    STRETCH_TASKS,
    Progress,
    Variant,
    Watched,
    experiment_main,
    format_table,
)
from dirigid_suite.paper_stretching import (
    AUTHORS_D_MAX,
    STRETCH_CONFIGURATIONS,
    STRETCH_VARIANTS,
    plot_stretching,
    stretch_record,
    stretching,
    stretching_table,
)
from dirigid_suite.paper_task_performance import (
    CAMERAS,
    PERF_VARIANTS,
    perf_record,
    plot_frames,
    plot_task_error,
    render_frame,
    task_performance,
    task_performance_table,
)
from dirigid_suite.paper_timing import (
    BENCH_CONTROLLERS,
    BENCH_STATES,
    PAPER_MODEL_EVALS,
    PAPER_TABLE_I_S,
    QUICK_BENCH_STATES,
    bench_controllers,
    bench_table,
    plot_bench,
    record_states,
    time_controllers,
)

__all__ = [
    # physical fidelity
    "hold_table", "hold_taut_experiment",
    # shared
    "BENCHMARK", "CONTROL_TASKS", "PERF_TASKS", "QUICK_STEPS", "STRETCH_TASKS", "Progress", "Variant", "Watched",
    "experiment_main", "format_table",
    # Fig. 7
    "AUTHORS_D_MAX", "STRETCH_CONFIGURATIONS", "STRETCH_VARIANTS", "plot_stretching", "stretch_record",
    "stretching", "stretching_table",
    # Fig. 8, 9
    "CAMERAS", "PERF_VARIANTS", "perf_record", "plot_frames", "plot_task_error", "render_frame",
    "task_performance", "task_performance_table",
    # Table I
    "BENCH_CONTROLLERS", "BENCH_STATES", "PAPER_MODEL_EVALS", "PAPER_TABLE_I_S", "QUICK_BENCH_STATES",
    "bench_controllers", "bench_table", "plot_bench", "record_states", "time_controllers",
]

"""The paper's numbers (Ruan, McConachie and Berenson, IROS 2018): the one copy that the experiments,
their figures and ``REPORT.md`` set the measurements beside.
"""

from __future__ import annotations

MACHINE = "i7-8700K"  # the paper's desktop (Section V-E), 3.7 GHz

# The column order of the paper's Tables I and II.
TABLE_TASKS = ("rope.wrapping_cylinder", "rope.matching_zig_path", "cloth.passing_single_pole",
               "cloth.covering_two_cylinders")

# Table I: mean time of one controller call [s], the benchmark and the new method (its
# projected-gradient optimiser). The table's column labels did not survive the paper's text; they
# are taken to be Table II's.
TABLE_I_S = {
    "benchmark": dict(zip(TABLE_TASKS, (0.0055, 0.0054, 0.0153, 0.0037), strict=True)),
    "new_method": dict(zip(TABLE_TASKS, (0.0342, 0.0834, 0.2363, 0.1008), strict=True)),
}
# The same in ms per task: (benchmark, new method).
TABLE_I_MS = {task: (round(1e3 * TABLE_I_S["benchmark"][task], 6), round(1e3 * TABLE_I_S["new_method"][task], 6))
              for task in TABLE_TASKS}

# Table II, bottom row: model evaluations per controller call of the new method.
MODEL_EVALS = dict(zip(TABLE_TASKS, (50.72, 143.5, 83.81, 63.32), strict=True))

# Fig. 4 and 5 are qualitative: per phase of the scripted motion, the new (directional-rigidity)
# model's error against the diminishing-rigidity benchmark's.
MODEL_ACCURACY = {"pull": "lower", "turn": "comparable", "pull back": "lower"}


def _numbers(values, fmt: str) -> str:
    return ", ".join(format(v, fmt) for v in values)


def _table_i_note() -> str:
    bm = [1e3 * TABLE_I_S["benchmark"][t] for t in TABLE_TASKS]
    nm = [1e3 * TABLE_I_S["new_method"][t] for t in TABLE_TASKS]
    return (f"Paper ({MACHINE}): benchmark {_numbers(bm, '.1f')} ms per call; new method {_numbers(nm, '.1f')} ms "
            f"({min(nm):.0f}-{max(nm):.0f} ms) with {_numbers(MODEL_EVALS.values(), '.1f')} model evaluations "
            "per call.")


# What the paper reports for each controller experiment, in words (the report's section notes).
STRETCHING_NOTE = ("Paper: the benchmark's gamma keeps growing past gamma_s (rope 1.1, cloth 1.1667; the cloth "
                   "tears after about 2 s) while the new controller's (s_s = 0.4) stays near it; on the cloth "
                   "s_s = 0.4, 0.6 and 0.8 all level off before a tear.")
TASK_PERFORMANCE_NOTE = ("Paper: both controllers reach about the same configurations (the zig path stops in a "
                         "local minimum, the two cylinders get covered).")
TABLE_I_NOTE = _table_i_note()

"""The stretching study's acceptance lines, judged from its episode summaries.

Each line says what it checks, whether it holds, and the numbers it was judged on, so that a study
run (``tools/stretching.py --scenes acceptance`` or ``robust`` or ``extra``) ends with its verdict
instead of a table to be read against the criteria by hand:

- ``rope.wrapping_cylinder`` and ``cloth.passing_single_pole``: ``dirigid`` never torn, max gamma
  <= gamma_s + 0.05, at most 5% of steps above gamma_s + 0.02 (worst seed), mean final task error
  within 10% of the cone-only controller's; the benchmark exceeds gamma_s on every seed;
- ``cloth.covering_two_cylinders`` and ``rope.matching_zig_path``: no tear, error within 10%;
- robustness (``dirigid name=value`` labels): the first set of lines, against the cone-only
  controller's error on the same task (from the acceptance records);
- unseen scenes (``extra.*``): ``dirigid`` never torn and below the benchmark's max gamma.

A mean final error comes with its standard error over seeds (``std / sqrt(n)``): per-seed errors of
the cloth tasks spread over a factor of five, so a 10% line can sit inside one standard error.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import dirigid_suite

GAMMA_MARGIN = 0.05  # max gamma at most gamma_s + this
ABOVE_MARGIN = 0.02  # a step counts as above when gamma > gamma_s + this (the study counts them)
ABOVE_SHARE = 0.05  # share of steps above, worst seed
ERROR_RATIO = 1.10  # mean final error at most this times the cone-only controller's
STRETCH_TASKS = dirigid_suite.STRETCHING  # (domain, task): the stretching lines and the error line
ERROR_TASKS = (("cloth", "covering_two_cylinders"), ("rope", "matching_zig_path"))  # no tear, the error line
STRETCH_SCENES = tuple(f"{d}.{t}" for d, t in STRETCH_TASKS)
ERROR_SCENES = tuple(f"{d}.{t}" for d, t in ERROR_TASKS)
DIRIGID, CONE_ONLY, BENCHMARK = "dirigid", "dirigid cone-only", "benchmark"


@dataclasses.dataclass(frozen=True)
class Verdict:
    """One acceptance line on one scene and controller label: ``passed`` and the numbers behind it."""

    scene: str
    label: str
    line: str
    passed: bool
    detail: str


def mean_and_se(values) -> tuple[float, float]:
    """Mean and standard error (``std / sqrt(n)``, ``ddof=1``; 0 for one value) of ``values``."""
    v = np.asarray(values, float)
    if not v.size:
        return math.nan, math.nan
    se = float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else 0.0
    return float(v.mean()), se


def mean_and_se_text(values) -> str:
    """``"mean +- se"`` of ``values`` (4 and 2 significant digits)."""
    mean, se = mean_and_se(values)
    return f"{mean:.4g} +- {se:.2g}"


def group_records(records) -> dict[tuple[str, str], list[dict]]:
    """The records by (scene, controller label), in the order they first appear."""
    out: dict[tuple[str, str], list[dict]] = {}
    for r in records:
        out.setdefault((r["scene"], r["label"]), []).append(r)
    return out


def _torn_line(scene: str, label: str, rs: list[dict]) -> Verdict:
    torn = sum(r["torn"] for r in rs)
    return Verdict(scene, label, "never torn", torn == 0, f"{torn}/{len(rs)} torn")


def _stretch_lines(scene: str, label: str, rs: list[dict]) -> list[Verdict]:
    gamma_s = rs[0]["gamma_s"]
    top = max(r["max_gamma"] for r in rs)
    above = max(r["steps_above"] / max(r["steps"], 1) for r in rs)
    return [
        _torn_line(scene, label, rs),
        Verdict(scene, label, f"max gamma <= gamma_s + {GAMMA_MARGIN}", top <= gamma_s + GAMMA_MARGIN,
                f"{top:.3f} against {gamma_s + GAMMA_MARGIN:.4f}"),
        Verdict(scene, label, f"steps above gamma_s + {ABOVE_MARGIN} <= {ABOVE_SHARE:.0%}", above <= ABOVE_SHARE,
                f"worst seed {above:.1%}"),
    ]


def _error_line(scene: str, label: str, rs: list[dict], reference: list[dict] | None) -> Verdict:
    line = f"mean final error within {ERROR_RATIO - 1:.0%} of the cone-only controller's"
    errors = [r["final_error"] for r in rs]
    if not reference:
        return Verdict(scene, label, line, False, f"{mean_and_se_text(errors)}; no cone-only runs to compare")
    ref_errors = [r["final_error"] for r in reference]
    mean, ref = float(np.mean(errors)), float(np.mean(ref_errors))
    ratio = mean / ref if ref > 0 else (1.0 if mean == 0 else math.inf)
    return Verdict(scene, label, line, ratio <= ERROR_RATIO,
                   f"{mean_and_se_text(errors)} against {mean_and_se_text(ref_errors)} (x{ratio:.2f}, n={len(rs)})")


def verdicts(records) -> list[Verdict]:
    """Every acceptance line the ``records`` (the study's episode summaries) can judge."""
    groups = group_records(records)
    out: list[Verdict] = []
    for (scene, label), rs in groups.items():
        reference = groups.get((scene, CONE_ONLY))
        robust = label.startswith(DIRIGID + " ") and label != CONE_ONLY
        if scene in STRETCH_SCENES and (label == DIRIGID or robust):
            out += _stretch_lines(scene, label, rs)
            out.append(_error_line(scene, label, rs, reference))
        elif scene in STRETCH_SCENES and label == BENCHMARK:
            over = sum(r["max_gamma"] > r["gamma_s"] for r in rs)
            out.append(Verdict(scene, label, "exceeds gamma_s", over == len(rs), f"on {over}/{len(rs)} seeds"))
        elif scene in ERROR_SCENES and label == DIRIGID:
            out += [_torn_line(scene, label, rs), _error_line(scene, label, rs, reference)]
        elif scene.startswith("extra.") and label == DIRIGID:
            out.append(_torn_line(scene, label, rs))
            bench = groups.get((scene, BENCHMARK))
            top = max(r["max_gamma"] for r in rs)
            if bench:
                other = max(r["max_gamma"] for r in bench)
                out.append(Verdict(scene, label, "max gamma below the benchmark's", top < other,
                                   f"{top:.3f} against {other:.3f}"))
    return out


def verdict_table(records) -> str:
    """The verdicts as text, one line each, and how many hold."""
    found = verdicts(records)
    lines = [f"{'PASS' if v.passed else 'FAIL'}  {v.scene:<30} {v.label:<34} {v.line}: {v.detail}" for v in found]
    lines.append(f"{sum(v.passed for v in found)} of {len(found)} acceptance lines hold")
    return "\n".join(lines)

"""The stretching study's acceptance lines judged from episode summaries (synthetic records)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dirigid_suite.experiments.stretching_verdicts import mean_and_se, verdict_table, verdicts

ROPE = "rope.wrapping_cylinder"


def record(scene, label, seed, *, max_gamma=1.08, above=0, error=10.0, torn=False, gamma_s=1.1, steps=100):
    return {"scene": scene, "label": label, "seed": seed, "gamma_s": gamma_s, "max_gamma": max_gamma,
            "steps_above": above, "steps": steps, "torn": torn, "final_error": error}


def lines(found, scene, label):
    return {v.line: v for v in found if v.scene == scene and v.label == label}


def test_mean_and_se_is_the_standard_error_over_seeds():
    mean, se = mean_and_se([1.0, 2.0, 3.0, 6.0])
    assert mean == pytest.approx(3.0)
    assert se == pytest.approx(np.std([1.0, 2.0, 3.0, 6.0], ddof=1) / 2.0)
    assert mean_and_se([4.0]) == (4.0, 0.0)
    assert all(math.isnan(x) for x in mean_and_se([]))


def test_a_run_inside_every_limit_passes_every_line():
    recs = [record(ROPE, "dirigid", s, error=10.5) for s in range(3)]
    recs += [record(ROPE, "dirigid cone-only", s, error=10.0) for s in range(3)]
    recs += [record(ROPE, "benchmark", s, max_gamma=1.3, torn=True) for s in range(3)]
    found = verdicts(recs)
    assert len(found) == 5 and all(v.passed for v in found)
    assert verdict_table(recs).endswith("5 of 5 acceptance lines hold")


@pytest.mark.parametrize("field, value, line", [
    ("torn", True, "never torn"),
    ("max_gamma", 1.1501, "max gamma <= gamma_s + 0.05"),
    ("above", 6, "steps above gamma_s + 0.02 <= 5%"),
    ("error", 11.1, "mean final error within 10% of the cone-only controller's"),
])
def test_each_limit_fails_its_own_line_only(field, value, line):
    recs = [record(ROPE, "dirigid", 0, **{field: value}), record(ROPE, "dirigid", 1)]
    recs += [record(ROPE, "dirigid cone-only", s, error=10.0) for s in range(2)]
    if field == "error":  # the mean of 11.1 and 10.0 is within 10%: both seeds must be over
        recs[1]["final_error"] = 11.1
    found = lines(verdicts(recs), ROPE, "dirigid")
    assert not found[line].passed
    assert all(v.passed for k, v in found.items() if k != line)


def test_a_benchmark_below_gamma_s_on_one_seed_fails_and_robust_labels_are_judged():
    recs = [record(ROPE, "benchmark", 0, max_gamma=1.2), record(ROPE, "benchmark", 1, max_gamma=1.09)]
    recs += [record(ROPE, "dirigid kappa=0.625", s, above=20) for s in range(2)]
    recs += [record(ROPE, "dirigid cone-only", s) for s in range(2)]
    found = verdicts(recs)
    assert not lines(found, ROPE, "benchmark")["exceeds gamma_s"].passed
    robust = lines(found, ROPE, "dirigid kappa=0.625")
    assert not robust["steps above gamma_s + 0.02 <= 5%"].passed
    assert robust["mean final error within 10% of the cone-only controller's"].passed


def test_unseen_scenes_compare_max_gamma_with_the_benchmark_and_missing_references_fail():
    scene = "extra.rope_box_edge"
    recs = [record(scene, "dirigid", 0, max_gamma=1.07), record(scene, "benchmark", 0, max_gamma=1.07)]
    recs += [record("rope.matching_zig_path", "dirigid", 0, error=0.05)]
    found = verdicts(recs)
    assert not lines(found, scene, "dirigid")["max gamma below the benchmark's"].passed  # a tie is not better
    zig = lines(found, "rope.matching_zig_path", "dirigid")
    assert zig["never torn"].passed
    assert not zig["mean final error within 10% of the cone-only controller's"].passed
    assert "no cone-only runs" in zig["mean final error within 10% of the cone-only controller's"].detail

"""The paper's controller experiments (Fig. 7, 8, 9, Table I) in quick mode: files and keys."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import controllers
import dirigid_suite
from dirigid_suite.experiments import figures
from dirigid_suite.experiments.closed_loop_timing import time_closed_loop
from dirigid_suite.experiments.io import write_json
from dirigid_suite.experiments.paper_common import CONTROL_TASKS, PAPER_QUICK_STEPS
from dirigid_suite.experiments.paper_numbers import TABLE_I_NOTE
from dirigid_suite.experiments.stretching import AUTHORS_D_MAX, STRETCH_VARIANTS, stretching
from dirigid_suite.experiments.task_performance import CAMERAS, render_scatter, task_performance
from dirigid_suite.experiments.timing import BENCH_CONTROLLERS, QUICK_CLOSED_LOOP_STEPS, bench_controllers
from dirigid_suite.json_values import jsonable
from dirigid_suite.rollout import run_episode


def _numbers(x):
    """Every number in a JSON value (recursively)."""
    if isinstance(x, dict):
        for v in x.values():
            yield from _numbers(v)
    elif isinstance(x, list):
        for v in x:
            yield from _numbers(v)
    elif isinstance(x, (int, float)) and not isinstance(x, bool):
        yield x


def _check_json(path, returned):
    data = json.loads(path.read_text())
    assert data == returned
    nums = list(_numbers(data))
    assert nums and all(math.isfinite(v) for v in nums)
    return data


def _check_png(path):
    assert path.is_file() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", path


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("paper")


@pytest.mark.slow
def test_stretching_quick(out):
    data = _check_json(out / "stretching.json", stretching(out, quick=True))
    assert set(data["configurations"]) == {"task_d_max", "authors_d_max_0.002"}
    authors = data["configurations"]["authors_d_max_0.002"]
    assert all(t["d_max"] == pytest.approx(AUTHORS_D_MAX) for t in authors["tasks"].values())
    for cfg in data["configurations"].values():
        assert set(cfg["tasks"]) == {"rope.wrapping_cylinder", "cloth.passing_single_pole"}
        assert len(cfg["tasks"]["cloth.passing_single_pole"]["runs"]) == len(STRETCH_VARIANTS["cloth"])
        assert len(cfg["tasks"]["rope.wrapping_cylinder"]["runs"]) == len(STRETCH_VARIANTS["rope"])
        for task in cfg["tasks"].values():
            assert task["gamma_s"] > 1 and task["tear_strain"] > task["gamma_s"]
            for run in task["runs"].values():
                for key in ("max_stretch_ratio", "steps_above_gamma_s", "torn", "first_torn_step",
                            "max_stretch_ratio_after_cone", "cone_first_active_step", "max_edge_strain"):
                    assert key in run
                assert run["steps"] == PAPER_QUICK_STEPS
                assert run["max_stretch_ratio"] >= 1.0 - 1e-9
                assert len(run["series"]["stretch_ratio"]) == run["steps"]
                assert run["torn"] == (run["first_torn_step"] is not None)
            _check_png(out / task["png"])
    for name in ("stretching_rope", "stretching_cloth", "stretching_rope_dmax0.002", "stretching_cloth_dmax0.002"):
        _check_png(out / f"{name}.png")


@pytest.mark.slow
def test_task_performance_quick(out):
    data = _check_json(out / "task_performance.json", task_performance(out, quick=True))
    assert set(data["tasks"]) == {"rope.matching_zig_path", "cloth.covering_two_cylinders"}
    for task in data["tasks"].values():
        assert set(task["runs"]) == {"benchmark", "dirigid"}
        assert task["final_error_ratio_dirigid_over_benchmark"] > 0
        for run in task["runs"].values():
            for key in ("initial_task_error_m", "final_task_error_m", "success", "first_success_step"):
                assert key in run
            assert isinstance(run["success"], bool)
            _check_png(out / run["start_frame"])
            _check_png(out / run["end_frame"])
        _check_png(out / task["png"])
        _check_png(out / task["frames_png"])


@pytest.mark.slow
def test_bench_controllers_quick(out):
    data = _check_json(out / "bench_controllers.json", bench_controllers(out, quick=True, states=3))
    assert list(data["tasks"]) == [f"{d}.{t}" for d, t in CONTROL_TASKS]
    for task in data["tasks"].values():
        assert set(task["controllers"]) == set(BENCH_CONTROLLERS)
        for row in task["controllers"].values():
            assert row["calls"] == 3
            assert 0 < row["mean_ms"] <= row["max_ms"] and row["p95_ms"] <= row["max_ms"]
            assert row["mean_model_evals"] >= 1
        assert task["ratio_mean_dirigid_over_benchmark"] > 0
        assert set(task["closed_loop"]) == set(BENCH_CONTROLLERS)
        assert all(row["calls"] == QUICK_CLOSED_LOOP_STEPS for row in task["closed_loop"].values())
    _check_png(out / "bench_controllers.png")


def _steps(env, controller, steps):
    out = []
    run_episode(env, controller, steps=steps, observers=(lambda *step: out.append(step),))
    return out


def test_a_closed_loop_run_side_by_side_is_each_controller_s_own_episode():
    """Stepping the controllers' environments in turn changes none of their episodes: each timed
    episode sees the observations of the controller's episode run alone (the first pass, untimed,
    replays the same)."""
    seen = {}

    def make(label):
        controller = controllers.make(label)
        calls = seen.setdefault(label, [])
        original = controller.act

        def act(obs):
            calls.append(np.array(obs["points"], copy=True))
            return original(obs)

        controller.act = act
        return controller

    labels, steps = ("benchmark", "zero"), 4
    summary = time_closed_loop("rope", "matching_zig_path", labels, make, steps, 1,
                               lambda samples, failures: len(samples["wall_ms"]))
    assert summary == {label: steps for label in labels}
    for label in labels:
        env = dirigid_suite.load("rope", "matching_zig_path", task_kwargs={"random": 1})
        alone = [before["points"] for before, *_ in _steps(env, controllers.make(label), steps)]
        assert len(seen[label]) == 2 * steps
        for t, (first, timed, own) in enumerate(zip(seen[label][:steps], seen[label][steps:], alone, strict=True)):
            assert np.array_equal(first, own), (label, t, np.abs(first - own).max())
            assert np.array_equal(timed, own), (label, t, np.abs(timed - own).max())
    assert not np.array_equal(seen["benchmark"][-1], seen["zero"][-1])  # two different episodes


def test_own_loop_timing_over_several_seeds_pools_each_seeds_episode():
    """With ``seeds=2`` every controller runs its own episodes from seeds 1 and 2 (each the episode
    of that seed run alone), the calls are pooled and each seed's mean is kept."""
    seen_points = {}

    def make(label):
        controller = controllers.make(label)
        original = controller.act

        def act(obs):
            seen_points.setdefault(label, []).append(np.array(obs["points"], copy=True))
            return original(obs)

        controller.act = act
        return controller

    labels, steps = ("benchmark", "zero"), 3
    summary = time_closed_loop("rope", "matching_zig_path", labels, make, steps, 1, seeds=2)
    for label in labels:
        record = summary[label]
        assert record["calls"] == 2 * steps and len(record["per_seed_mean_ms"]) == 2
        assert np.mean(record["per_seed_mean_ms"]) == pytest.approx(record["mean_ms"])  # equal steps per seed
        seen = seen_points[label]
        assert len(seen) == 4 * steps  # two passes per seed
        for k, seed in enumerate((1, 2)):
            env = dirigid_suite.load("rope", "matching_zig_path", task_kwargs={"random": seed})
            alone = [before["points"] for before, *_ in _steps(env, controllers.make(label), steps)]
            timed = seen[(2 * k + 1) * steps:(2 * k + 2) * steps]
            assert all(np.array_equal(a, b) for a, b in zip(timed, alone, strict=True)), (label, seed)
    with pytest.raises(ValueError, match="seeds"):
        time_closed_loop("rope", "matching_zig_path", labels, make, steps, 1, seeds=0)


def test_the_scatter_fallback_draws_on_an_agg_canvas():
    env = dirigid_suite.load("rope", "matching_zig_path", task_kwargs={"random": 0})
    env.reset()
    image = render_scatter(env, CAMERAS["rope.matching_zig_path"], np.zeros(3), size=(120, 160))
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 2  # points drawn, not a blank canvas


def test_a_figure_draws_without_pyplot(tmp_path):
    fig, ax = figures.subplots(2, 1)
    ax.plot([0, 1], [1, 0])
    fig.savefig(tmp_path / "line.png")
    _check_png(tmp_path / "line.png")
    assert figures.pixels(fig).shape == (100, 200, 3)


def test_json_is_strict_and_what_is_returned_is_what_is_read(tmp_path):
    data = {"nan": float("nan"), "inf": np.inf, "array": np.array([1.0, np.nan]), "scalar": np.float32(0.5),
            "tuple": (1, "a"), 2: np.bool_(True)}
    written = write_json(data, tmp_path / "x.json")
    assert written == {"nan": None, "inf": None, "array": [1.0, None], "scalar": 0.5, "tuple": [1, "a"], "2": True}
    assert json.loads((tmp_path / "x.json").read_text()) == written == jsonable(data)


def test_the_table_i_note_is_made_from_the_numbers():
    assert TABLE_I_NOTE == ("Paper (i7-8700K): benchmark 5.5, 5.4, 15.3, 3.7 ms per call; new method 34.2, 83.4, "
                            "236.3, 100.8 ms (34-236 ms) with 50.7, 143.5, 83.8, 63.3 model evaluations per call.")

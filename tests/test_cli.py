"""Tests of the ``dirigid`` command line: every subcommand on a few steps, in-process."""

from __future__ import annotations

import csv
import sys

import pytest

from dirigid_suite import experiments
from dirigid_suite.cli import main


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "rope wrapping_cylinder" in out and "cloth pull_turn" in out
    assert "zero" in out and "scripted" in out


def test_run_prints_metrics_and_writes_a_recording(tmp_path, capsys):
    pytest.importorskip("rerun")
    from dirigid_suite.recording import read_recording

    rrd = tmp_path / "run.rrd"
    assert main(["run", "rope", "pull_turn", "--controller", "scripted", "--steps", "3", "--quiet",
                 "--rrd", str(rrd)]) == 0
    out = capsys.readouterr().out
    assert "max_stretch_ratio" in out and "rope.pull_turn" in out and "rerun" in out
    assert set(read_recording(rrd)["/object/points"]["Points3D:positions"]) == {0, 1, 2, 3}


@pytest.mark.parametrize("argv, names", [
    (["run", "rope", "nope"], ["rope wrapping_cylinder", "cloth pull_turn"]),
    (["run", "rope", "pull_turn", "--controller", "nope"], ["zero", "scripted"]),
    (["run", "rope", "pull_turn", "--controller", "scripted", "--set", "nope=1"], ["repeat"]),
    (["run", "rope", "pull_turn", "--gripper", "nope"], ["floating", "iiwa"]),
    (["run", "rope", "pull_turn", "--steps", "0"], ["--steps"]),
    (["compare", "--controllers", "zero", "--tasks", "rope.nope"], ["rope.pull_turn", "cloth.pull_turn"]),
    (["compare", "--controllers", "zero,nope"], ["nope", "scripted"]),
    (["compare", "--controllers", "zero", "--seeds", "a,b"], ["--seeds"]),
    (["compare", "--controllers", "zero", "--workers", "0"], ["--workers"]),
    (["bench", "--tasks", "rope.pull_turn,x.y"], ["rope.wrapping_cylinder"]),
    (["reproduce", "--tasks", "rope"], ["rope.pull_turn"]),
    (["nope"], ["list", "run", "compare", "bench", "reproduce"]),
])
def test_bad_arguments_are_usage_errors_naming_the_valid_choices(argv, names, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "usage:" in err
    for name in names:
        assert name in err, (name, err)


def test_compare_writes_one_row_per_episode_and_plots(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--controllers", "zero,scripted", "--tasks", "rope.pull_turn,cloth.pull_turn",
                 "--seeds", "0,1", "--steps", "3", "--workers", "2", "--out", str(out), "--record"]) == 0
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 8
    assert {(r["task"], r["controller"], r["seed"]) for r in rows} == {
        (t, c, s) for t in ("rope.pull_turn", "cloth.pull_turn") for c in ("zero", "scripted") for s in "01"
    }
    assert all(r["error"] == "" and float(r["steps"]) == 3 for r in rows)
    assert all(float(r["max_stretch_ratio"]) >= 1.0 - 1e-3 for r in rows)
    for name in ("final_task_error.png", "max_stretch_ratio.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = capsys.readouterr().out
    assert "| rope.pull_turn | scripted | 2 |" in table
    assert len(list((out / "rrd").glob("*.rrd"))) == 8  # --record: one recording per episode


def test_an_interrupted_compare_keeps_what_finished_and_resumes(tmp_path):
    out = tmp_path / "cmp"
    seen = []

    def interrupt_after_first(message):
        seen.append(message)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        experiments.compare(["zero"], ["rope.pull_turn"], [0, 1, 2], steps=2, out=out, log=interrupt_after_first)
    rows = experiments.read_results(out / "results.csv")
    assert len(rows) == 1 and len(seen) == 1
    rows = experiments.compare(["zero"], ["rope.pull_turn"], [0, 1, 2], steps=2, out=out, resume=True,
                               log=lambda m: None)
    assert [int(r["seed"]) for r in rows] == [0, 1, 2]
    assert len(experiments.read_results(out / "results.csv")) == 3


def test_a_failing_episode_is_a_row_with_its_error(tmp_path):
    # The scripted controller refuses tasks without a script.
    rows = experiments.compare(["scripted"], ["rope.wrapping_cylinder"], [0], steps=2, out=tmp_path,
                               log=lambda m: None)
    assert len(rows) == 1 and "no script" in rows[0]["error"]


def test_bench(capsys):
    assert main(["bench", "--tasks", "rope.pull_turn", "--steps", "3"]) == 0
    out = capsys.readouterr().out
    assert "rope.pull_turn" in out and "realtime_factor" in out and "steps_per_s" in out


def test_reproduce_writes_a_report_beside_the_paper(tmp_path, capsys):
    out = tmp_path / "rep"
    code = main(["reproduce", "--out", str(out), "--quick", "--steps", "3",
                 "--tasks", "rope.pull_turn,rope.wrapping_cylinder"])
    assert code == 0
    report = (out / "REPORT.md").read_text()
    assert "Model accuracy" in report and "`rope.pull_turn` | pull | 3 |" in report
    assert (out / "model_accuracy_rope.png").exists()
    # With --tasks the controller part is a plain comparison, set beside Table I (5.5 / 34.2 ms).
    assert "Table I" in report and "| `rope.wrapping_cylinder` | benchmark | 3 |" in report
    assert "| 5.5 |" in report and "| 34.2 |" in report
    rows = experiments.read_results(out / "compare" / "results.csv")
    assert {r["task"] for r in rows} == {"rope.wrapping_cylinder"}
    assert "Skipped" in report and "cloth.pull_turn" in report  # the tasks left out are named


def test_reproduce_runs_the_paper_experiment_functions(tmp_path, monkeypatch):
    paper = pytest.importorskip("dirigid_suite.paper_experiments")
    calls = []

    def fake(name):
        def run(out_dir, quick=False, seed=0):
            calls.append((name, quick, seed))
            return {"experiment": name}
        return run

    for _, name, table in experiments.PAPER_PARTS:
        monkeypatch.setattr(paper, name, fake(name))
        monkeypatch.setattr(paper, table, lambda data: f"table of {data['experiment']}")
    monkeypatch.setitem(sys.modules, "dirigid_suite.model_error", None)  # not the point here
    report, failed = experiments.reproduce(tmp_path, quick=True, seed=3, log=lambda m: None)
    text = report.read_text()
    assert not failed
    assert [c[0] for c in calls] == ["hold_taut_experiment", "stretching", "task_performance", "bench_controllers"]
    assert all(quick and seed == 3 for _, quick, seed in calls)
    for _, name, _ in experiments.PAPER_PARTS:
        assert f"table of {name}" in text
    assert "34-236 ms" in text and "Fig. 7" in text


def test_reproduce_says_what_it_skipped(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "dirigid_suite.model_error", None)  # import fails
    monkeypatch.setitem(sys.modules, "dirigid_suite.paper_experiments", None)
    monkeypatch.setattr(experiments, "REPRODUCE_CONTROLLERS", ("benchmark", "not_registered"))
    report, failed = experiments.reproduce(tmp_path, quick=True, log=lambda m: None)
    text = report.read_text()
    assert not failed
    assert "`dirigid_suite.model_error` is not available" in text
    assert "Controller comparison (Tables I, II; Fig. 7-9): needs" in text


def test_resume_reruns_episodes_of_another_kind(tmp_path):
    """Rows of a different step limit are kept in the file but do not count as done."""
    out = tmp_path / "cmp"
    args = ["compare", "--controllers", "zero", "--tasks", "rope.pull_turn", "--seeds", "0", "--out", str(out)]
    assert main(args + ["--steps", "2"]) == 0
    assert main(args + ["--steps", "3", "--resume"]) == 0
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert sorted(float(r["steps"]) for r in rows) == [2.0, 3.0]

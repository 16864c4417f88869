"""Tests of the ``dirigid`` command line: every subcommand on a few steps, in-process."""

from __future__ import annotations

import csv
import dataclasses
import json
import pathlib
import subprocess
import sys

import pytest

from dirigid_suite.cli import main
from dirigid_suite.experiments import compare as comparison
from dirigid_suite.experiments import progress
from dirigid_suite.experiments import reproduce as reproduction
from dirigid_suite.experiments.compare import compare, read_results
from dirigid_suite.experiments.report import PAPER_PARTS
from dirigid_suite.recording import read_recording

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "rope wrapping_cylinder" in out and "cloth pull_turn" in out
    assert "zero" in out and "scripted" in out


def test_run_prints_metrics_and_writes_a_recording(tmp_path, capsys):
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
    (["compare"], ["--controllers or --grid"]),
    (["compare", "--grid", "dirigid"], ["controller:option=v1,v2"]),
    (["compare", "--grid", "nope:k_g=1"], ["nope", "dirigid"]),
    (["compare", "--grid", "dirigid:nope=1,2"], ["--grid", "nope", "s_s", "k_g"]),
    (["compare", "--grid", "dirigid:s_s=0.4,1.5"], ["--grid", "s_s", "1.5"]),
    (["compare", "--controllers", "zero", "--address", "auto"], ["--address", "--backend ray"]),
    (["compare", "--controllers", "zero", "--backend", "ray", "--runtime-env", "[1]"], ["--runtime-env", "JSON"]),
    (["compare", "--controllers", "zero", "--backend", "nope"], ["local", "ray"]),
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


@pytest.mark.slow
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


def test_an_interrupted_compare_keeps_what_finished_and_resumes(tmp_path, monkeypatch):
    out = tmp_path / "cmp"
    run_one, started = comparison.run_one, []

    def interrupt_the_second(ep):
        started.append(ep)
        if len(started) == 2:
            raise KeyboardInterrupt
        return run_one(ep)

    monkeypatch.setattr(comparison, "run_one", interrupt_the_second)
    with pytest.raises(KeyboardInterrupt):
        compare(["zero"], ["rope.pull_turn"], [0, 1, 2], steps=2, out=out)
    assert len(read_results(out / "results.csv")) == 1
    monkeypatch.setattr(comparison, "run_one", run_one)
    rows = compare(["zero"], ["rope.pull_turn"], [0, 1, 2], steps=2, out=out, resume=True)
    assert [int(r["seed"]) for r in rows] == [0, 1, 2]
    assert len(read_results(out / "results.csv")) == 3


def test_a_failing_episode_is_a_row_with_its_error(tmp_path):
    # The scripted controller refuses tasks without a script.
    rows = compare(["scripted"], ["rope.wrapping_cylinder"], [0], steps=2, out=tmp_path)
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
    rows = read_results(out / "compare" / "results.csv")
    assert {r["task"] for r in rows} == {"rope.wrapping_cylinder"}
    assert "Skipped" in report and "cloth.pull_turn" in report  # the tasks left out are named


def test_reproduce_runs_the_paper_experiment_functions(tmp_path, monkeypatch):
    calls = []

    def fake(name):
        def run(out_dir, quick=False, seed=0):
            calls.append((name, quick, seed))
            return {"experiment": name}
        return run

    parts = tuple(dataclasses.replace(part, run=fake(part.name), table=lambda d: f"table of {d['experiment']}")
                  for part in PAPER_PARTS)
    monkeypatch.setattr(reproduction, "PAPER_PARTS", parts)
    monkeypatch.setattr(reproduction, "model_accuracy_section", lambda *args: [])  # not the point here
    report, failed = reproduction.reproduce(tmp_path, quick=True, seed=3)
    text = report.read_text()
    assert not failed
    assert [c[0] for c in calls] == ["hold_taut_experiment", "stretching", "task_performance", "bench_controllers"]
    assert all(quick and seed == 3 for _, quick, seed in calls)
    for part in PAPER_PARTS:
        assert f"table of {part.name}" in text and f"`{part.name}/{part.json}`" in text
    assert "34-236 ms" in text and "Fig. 7" in text


def test_a_failing_part_is_reported_and_the_others_still_run(tmp_path, monkeypatch):
    def broken(out_dir, quick=False, seed=0):
        raise RuntimeError("no solver")

    def held(out_dir, quick=False, seed=0):
        return {}

    parts = (dataclasses.replace(PAPER_PARTS[1], run=broken),
             dataclasses.replace(PAPER_PARTS[0], run=held, table=lambda data: "held table"))
    monkeypatch.setattr(reproduction, "PAPER_PARTS", parts)
    monkeypatch.setattr(reproduction, "model_accuracy_section", lambda *args: [])
    report, failed = reproduction.reproduce(tmp_path, quick=True)
    assert failed == ["Stretching avoidance (paper Fig. 7) failed: RuntimeError: no solver"]
    assert "held table" in report.read_text() and "## Failed" in report.read_text()


def test_reproduce_says_what_it_skipped(tmp_path, monkeypatch):
    monkeypatch.setattr(reproduction, "REPRODUCE_CONTROLLERS", ("benchmark", "not_registered"))
    report, failed = reproduction.reproduce(tmp_path, quick=True, tasks=["rope.wrapping_cylinder"])
    text = report.read_text()
    assert not failed
    assert "Controller comparison (Tables I, II; Fig. 7-9): needs" in text
    assert "Tasks left out (`--tasks`)" in text and "rope.pull_turn" in text


def test_resume_reruns_episodes_of_another_kind(tmp_path):
    """Rows of a different step limit are kept in the file but do not count as done."""
    out = tmp_path / "cmp"
    args = ["compare", "--controllers", "zero", "--tasks", "rope.pull_turn", "--seeds", "0", "--out", str(out)]
    assert main(args + ["--steps", "2"]) == 0
    assert main(args + ["--steps", "3", "--resume"]) == 0
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert sorted(float(r["steps"]) for r in rows) == [2.0, 3.0]


def test_progress_is_off_without_a_terminal_and_still_counts_steps():
    assert not progress.shown()  # pytest captures stderr: no terminal
    with progress.quiet(False), progress.steps(3, "steps") as bar:
        for _ in range(3):
            bar(None, None, None, None)
    assert bar.done == 3
    assert list(progress.each(["a", "b"], "items")) == ["a", "b"]


TOOLS = sorted(p.name for p in (ROOT / "tools").glob("*.py"))


@pytest.mark.parametrize("script", TOOLS)
def test_every_tools_script_parses_its_command_line(script):
    run = subprocess.run([sys.executable, str(ROOT / "tools" / script), "--help"], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0 and "usage:" in run.stdout, run.stderr


def test_the_model_accuracy_script_writes_its_json_and_figure(tmp_path):
    run = subprocess.run([sys.executable, str(ROOT / "tools" / "model_accuracy.py"), "--out", str(tmp_path),
                          "--steps", "3", "--objects", "rope"], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    data = json.loads((tmp_path / "model_accuracy.json").read_text())
    assert data["objects"]["rope"]["phases"]["pull"]["steps"] == 3
    assert (tmp_path / "model_accuracy_rope.png").read_bytes()[:4] == b"\x89PNG"
    assert "rope    pull" in run.stdout and "steps" not in run.stderr  # no progress bar drawn into a pipe

"""Parameter grids and the Ray backend of ``dirigid compare`` (short rope episodes).

The Ray tests start a local Ray runtime of 2 CPUs themselves (one for the module, about 4 s) and are
marked slow. Ray is an optional extra of the package but part of ``[test]``: without it they fail.
"""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from dirigid_suite.cli import main
from dirigid_suite.experiments import compare as comparison
from dirigid_suite.experiments import ray_backend, sweeps
from dirigid_suite.experiments.compare import WALL_CLOCK_FIELDS, Episode, compare, read_results, run_one

TASK = "rope.wrapping_cylinder"  # a rope settles in 0.1-0.3 s, and the dirigid options change its numbers
GRID = {"dirigid": {"s_s": [0.4, 0.6], "k_g": [2, 8]}}


def csv_rows(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def header(path) -> list[str]:
    with open(path, newline="") as f:
        return next(csv.reader(f))


def same_episode(row: dict) -> dict:
    """A row without the columns that measure the machine (two runs of one episode differ there)."""
    return {k: v for k, v in row.items() if k not in WALL_CLOCK_FIELDS}


# -- grids --------------------------------------------------------------------------------------------


def test_a_grid_entry_reads_its_values_as_set_values():
    assert sweeps.parse_grid_entry("dirigid:s_s=0.4,0.6") == ("dirigid", "s_s", [0.4, 0.6])
    assert sweeps.parse_grid_entry(" dirigid : stretching = cone,rows ") == ("dirigid", "stretching", ["cone", "rows"])
    assert sweeps.parse_grid_entry("x:t=(1, 2),[3],'a,b'") == ("x", "t", [(1, 2), [3], "a,b"])
    assert math.isnan(sweeps.parse_grid_entry("x:v=nan")[2][0])
    for bad in ("dirigid", "dirigid:s_s", ":s_s=1", "dirigid:=1", "dirigid:s_s=0.4,"):
        with pytest.raises(ValueError, match="controller:option=v1,v2"):
            sweeps.parse_grid_entry(bad)


def test_entries_of_one_controller_multiply_and_an_option_twice_is_an_error():
    grid = sweeps.grid_from_entries(["dirigid:s_s=0.4,0.6", "dirigid:k_g=2,4,8", "benchmark:k_t=1"])
    assert grid == {"dirigid": {"s_s": [0.4, 0.6], "k_g": [2, 4, 8]}, "benchmark": {"k_t": [1]}}
    with pytest.raises(ValueError, match="given twice"):
        sweeps.grid_from_entries(["dirigid:s_s=0.4", "dirigid:s_s=0.6"])


def test_variants_are_the_named_controllers_then_every_combination():
    found = sweeps.variants(["zero", "dirigid"], {"dirigid": {"s_s": [0.4, 0.6], "k_g": [2, 4]}})
    # dirigid has a grid: it runs its grid, not its defaults; the last option varies fastest.
    assert [v.label for v in found] == ["zero", "dirigid[k_g=2,s_s=0.4]", "dirigid[k_g=4,s_s=0.4]",
                                        "dirigid[k_g=2,s_s=0.6]", "dirigid[k_g=4,s_s=0.6]"]
    assert found[1].options == (("k_g", 2.0), ("s_s", 0.4))  # as the config holds them: 2 -> 2.0
    assert found[1].key == '{"k_g": 2.0, "s_s": 0.4}'
    assert sweeps.option_names(found) == ("k_g", "s_s")
    # 2 and 2.0 are one setting: one variant.
    assert len(sweeps.variants([], {"dirigid": {"k_g": [2, 2.0]}})) == 1


@pytest.mark.parametrize("grid, message", [
    ({"dirigid": {"nope": [1]}}, "no option"),
    ({"dirigid": {"s_s": [0.4, 1.5]}}, "s_s"),
    ({"dirigid": {"k_g": ["fast"]}}, "k_g must be float"),
    ({"nope": {"k_g": [1]}}, "unknown controller"),
])
def test_a_bad_grid_fails_before_any_episode(grid, message, tmp_path, monkeypatch):
    monkeypatch.setattr(comparison, "run_one", lambda ep: pytest.fail("an episode ran"))
    with pytest.raises(ValueError, match=message):
        compare([], [TASK], [0], steps=2, out=tmp_path, grid=grid)
    assert not (tmp_path / "results.csv").exists()


def test_a_grid_gives_a_row_per_combination_with_its_options_in_columns(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--controllers", "zero", "--grid", "dirigid:s_s=0.4,0.6", "--grid", "dirigid:k_g=2,8",
                 "--tasks", TASK, "--steps", "3", "--out", str(out)]) == 0
    rows = csv_rows(out / "results.csv")
    assert header(out / "results.csv")[:5] == ["task", "controller", "variant", "k_g", "s_s"]
    assert [r["variant"] for r in rows] == ["zero", "dirigid[k_g=2,s_s=0.4]", "dirigid[k_g=8,s_s=0.4]",
                                            "dirigid[k_g=2,s_s=0.6]", "dirigid[k_g=8,s_s=0.6]"]
    assert (rows[0]["k_g"], rows[0]["s_s"], rows[0]["options"]) == ("", "", "{}")  # not swept: empty
    assert (rows[2]["k_g"], rows[2]["s_s"]) == ("8.0", "0.4")
    assert all(r["error"] == "" for r in rows)
    # k_g changes the episode (the grid is not five copies of one run).
    assert rows[1]["final_task_error"] != rows[2]["final_task_error"]
    assert "| rope.wrapping_cylinder | dirigid[k_g=8,s_s=0.6] | 1 |" in capsys.readouterr().out
    assert (out / "series" / f"{TASK}__dirigid-k_g=8-s_s=0.6__seed0.npz").exists()


def test_resume_runs_only_the_combinations_not_done(tmp_path, monkeypatch):
    out = tmp_path / "cmp"
    first = compare([], [TASK], [0], steps=2, out=out, grid={"dirigid": {"s_s": [0.4, 0.6]}})
    ran = []
    monkeypatch.setattr(comparison, "run_one", lambda ep: ran.append(ep) or run_one(ep))
    rows = compare(["zero"], [TASK], [0], steps=2, out=out, resume=True, grid={"dirigid": {"s_s": [0.4, 0.6, 0.8]}})
    assert sorted(ep.variant.label for ep in ran) == ["dirigid[s_s=0.8]", "zero"]
    assert [r["variant"] for r in rows] == ["zero", "dirigid[s_s=0.4]", "dirigid[s_s=0.6]", "dirigid[s_s=0.8]"]
    assert rows[1]["final_task_error"] == first[0]["final_task_error"]  # kept, not run again
    assert len(read_results(out / "results.csv")) == 4


def test_a_results_file_from_before_grids_resumes(tmp_path, monkeypatch):
    out = tmp_path / "cmp"
    compare(["zero"], [TASK], [0, 1], steps=2, out=out)
    path = out / "results.csv"
    old = [{k: v for k, v in r.items() if k not in ("variant", "options")} for r in csv_rows(path)]
    with open(path, "w", newline="") as f:  # the columns of the file before grids
        writer = csv.DictWriter(f, list(old[0]))
        writer.writeheader()
        writer.writerows(old)
    monkeypatch.setattr(comparison, "run_one", lambda ep: pytest.fail(f"{ep} ran again"))
    rows = compare(["zero"], [TASK], [0, 1], steps=2, out=out, resume=True)
    assert [r["variant"] for r in rows] == ["zero", "zero"]
    on_disk = [(r["variant"], r["options"], r["seed"]) for r in csv_rows(path)]
    assert on_disk == [("zero", "{}", "0"), ("zero", "{}", "1")]  # filled in, integers kept


def test_resume_refuses_a_file_that_is_not_a_results_file(tmp_path, capsys):
    (tmp_path / "results.csv").write_text("a,b\n1,2\n")
    with pytest.raises(SystemExit) as exit_info:
        main(["compare", "--controllers", "zero", "--tasks", TASK, "--out", str(tmp_path), "--resume"])
    assert exit_info.value.code == 2
    assert "not a results file" in capsys.readouterr().err
    assert (tmp_path / "results.csv").read_text() == "a,b\n1,2\n"  # left as it was


# -- the Ray backend ----------------------------------------------------------------------------------


def test_without_ray_the_ray_backend_is_a_usage_error_saying_how_to_install_it(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(ray_backend, "available", lambda: False)
    with pytest.raises(SystemExit) as exit_info:
        main(["compare", "--controllers", "zero", "--tasks", TASK, "--backend", "ray", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert 'pip install -e ".[ray]"' in capsys.readouterr().err
    with pytest.raises(ray_backend.BackendError, match="pip install"):
        compare(["zero"], [TASK], [0], out=tmp_path, backend="ray")


def test_a_shipped_episode_returns_its_files_instead_of_writing_them(tmp_path):
    series = tmp_path / "ep.npz"
    row, files, log = ray_backend.run_shipped(run_one, Episode(TASK, "zero", 0, steps=2, series=str(series)),
                                              outputs=("rrd", "series"))
    assert row["steps"] == 2 and row["error"] == "" and log == ""
    assert not series.exists() and list(files) == [str(series)]  # the driver writes it, not the worker
    series.write_bytes(files[str(series)])
    assert len(np.load(series)["task_error"]) == 2


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray runtime of 2 CPUs for the module; ``compare`` uses it and leaves it running."""
    import ray  # in the [test] extra: a missing Ray fails here, it is not skipped

    ray.init(num_cpus=2, include_dashboard=False, logging_level="warning", log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.mark.slow
def test_ray_gives_the_rows_of_the_local_backend(local_ray, tmp_path):
    """A 2 x 2 x 2 grid (s_s x k_g x seeds): the same rows, numbers and files as the local pool."""
    kwargs = {"steps": 4, "grid": GRID}
    local = compare([], [TASK], [0, 1], out=tmp_path / "local", **kwargs)
    remote = compare([], [TASK], [0, 1], out=tmp_path / "ray", backend="ray", workers=2, **kwargs)
    assert len(local) == 8 and all(not r["error"] for r in local)
    assert [same_episode(r) for r in remote] == [same_episode(r) for r in local]
    on_disk = {name: sorted(map(same_episode, read_results(tmp_path / name / "results.csv")),
                            key=lambda r: (r["variant"], r["seed"])) for name in ("local", "ray")}
    assert on_disk["ray"] == on_disk["local"]
    shipped = sorted(p.name for p in (tmp_path / "ray" / "series").iterdir())
    assert shipped == sorted(p.name for p in (tmp_path / "local" / "series").iterdir()) and len(shipped) == 8


@pytest.mark.slow
def test_ray_resumes_and_a_failed_episode_is_a_row(local_ray, tmp_path, capsys):
    out = tmp_path / "cmp"
    compare([], [TASK], [0], steps=2, out=out, backend="ray", grid={"dirigid": {"s_s": [0.4]}})
    # The scripted controller refuses a task without a script: a row with its error, its traceback on stderr.
    rows = compare(["scripted"], [TASK], [0], steps=2, out=out, backend="ray", resume=True,
                   grid={"dirigid": {"s_s": [0.4, 0.6]}})
    assert [(r["variant"], bool(r["error"])) for r in rows] == [
        ("scripted", True), ("dirigid[s_s=0.4]", False), ("dirigid[s_s=0.6]", False)]
    assert "no script" in rows[0]["error"] and "no script" in capsys.readouterr().err
    assert len(read_results(out / "results.csv")) == 3


@pytest.mark.slow
def test_a_task_the_workers_cannot_import_is_a_row_saying_so(local_ray, tmp_path, monkeypatch):
    # A module only this process can import: what a node without the package installed sees.
    (tmp_path / "driver_only.py").write_text("def run(job):\n    return {}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import driver_only

    rows = []
    with ray_backend.runtime() as rt:
        ray_backend.run_jobs(rt, [Episode(TASK, "zero", 0, steps=2)], driver_only.run, rows.append,
                             comparison.failed_row)
    assert len(rows) == 1 and rows[0]["variant"] == "zero"
    assert "No module named 'driver_only'" in rows[0]["error"] and "importable on every Ray node" in rows[0]["error"]

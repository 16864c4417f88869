"""Every bad input is a one-line error naming the option and what is valid, before any real work."""

from __future__ import annotations

import pytest

import controllers
from dirigid_suite import cli

CLI_CASES = [
    (["run", "rope", "pull_turn", "--seed", "-1"], "--seed"),
    (["run", "rope", "pull_turn", "--rrd", "/nonexistent-folder/x.rrd"], "--rrd"),
    (["run", "rope", "wrapping_cylinder", "--controller", "scripted"], "no scripted command"),
    (["run", "rope", "pull_turn", "--controller", "benchmark", "--set", "k_t=-2"], "k_t"),
    (["run", "rope", "pull_turn", "--controller", "dirigid", "--set", "tol=0"], "tol"),
    (["run", "rope", "pull_turn", "--controller", "dirigid", "--set", "max_iter=-3"], "max_iter"),
    (["run", "rope", "pull_turn", "--controller", "dirigid", "--set", "k_g=nan"], "k_g"),
    (["run", "rope", "pull_turn", "--controller", "dirigid", "--set", "cone_sides=0"], "cone_sides"),
    (["run", "rope", "pull_turn", "--controller", "dirigid_pgd", "--set", "fd_step=0"], "fd_step"),
    (["run", "rope", "pull_turn", "--controller", "dirigid_pgd", "--set", "iterations=-1"], "iterations"),
    (["run", "rope", "pull_turn", "--controller", "nosuch"], "unknown controller"),
    (["run", "rope", "nosuch"], "unknown task"),
    (["compare", "--controllers", "zero", "--out", "/proc/cmp"], "--out"),
    (["run", "rope", "pull_turn", "--rrd", "/proc/x.rrd"], "--rrd"),
    (["run", "rope", "pull_turn", "--rrd", "/no/such/folder/x.rrd"], "--rrd"),
    (["run", "rope", "pull_turn", "--seed", "-1"], "--seed"),
    (["run", "rope", "pull_turn", "--controller", "benchmark", "--set", "k_t=-2"], "k_t"),
    (["run", "rope", "wrapping_cylinder", "--controller", "scripted"], "scripted"),
    (["run", "rope", "pull_turn", "--steps", "0"], "--steps"),
]


@pytest.mark.parametrize(("argv", "names"), CLI_CASES, ids=[" ".join(a[1:]) for a, _ in CLI_CASES])
def test_cli_bad_input_is_a_one_line_usage_error(argv, names, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert len(err) == 1 and names in err[0], err


PYTHON_CASES = [
    ("dirigid", {"k_g": float("inf")}, "k_g"),
    ("dirigid", {"s_s": 1.0}, "s_s"),
    ("dirigid", {"stretching": "both"}, "stretching"),
    ("dirigid_pgd", {"path_stretch": "edges"}, "path_stretch"),
    ("dirigid", {"reversal_shrink": 0.0}, "reversal_shrink"),
    ("dirigid", {"trust_shrink": 1.5}, "trust_shrink"),
    ("dirigid_pgd", {"trust_levels": 0}, "trust_levels"),
    ("dirigid", {"pair_follow": float("nan")}, "pair_follow"),
    ("dirigid", {"solver": "gurobi"}, "solver"),
    ("benchmark", {"solve": "exact"}, "solve"),
    ("benchmark", {"lambda_floor": -1.0}, "lambda_floor"),
    ("dirigid_pgd", {"shrink": 1.5}, "shrink"),
]


@pytest.mark.parametrize(("name", "options", "word"), PYTHON_CASES, ids=[f"{n} {o}" for n, o, _ in PYTHON_CASES])
def test_make_refuses_out_of_range_options(name, options, word):
    with pytest.raises(ValueError, match=word):
        controllers.make(name, **options)

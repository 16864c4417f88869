"""The README's tables are generated from the registries, and its example controller works."""

from __future__ import annotations

import importlib.util
import pathlib
import sys

import numpy as np
import pytest

import controllers
import dirigid_suite
from controllers import registry
from dirigid_suite.experiments import docs
from dirigid_suite.rollout import run_episode

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


@pytest.mark.parametrize("key", ["tasks", "controllers"])
def test_readme_holds_exactly_the_generated_table(key):
    text = README.read_text()
    assert docs.section(text, key) == docs.tables()[key], (
        f"the README's {key} table is out of date: run `python -m dirigid_suite.experiments.docs README.md`"
    )


def test_generated_tables_list_every_registered_name():
    tasks, ctrls = docs.tasks_table(), docs.controllers_table()
    for domain, task in dirigid_suite.ALL_TASKS:
        assert f"`{domain}.{task}`" in tasks
    for name in ("benchmark", "dirigid", "dirigid_pgd", "scripted", "zero"):
        assert f"| `{name}` |" in ctrls


def test_update_rewrites_only_between_the_markers():
    begin, end = docs.MARKERS["tasks"]
    cbegin, cend = docs.MARKERS["controllers"]
    stale = f"intro\n{begin}\nold\n{end}\nmiddle\n{cbegin}\nold\n{cend}\noutro\n"
    new = docs.update(stale)
    assert new.startswith("intro\n") and "\nmiddle\n" in new and new.endswith("\noutro\n")
    assert docs.section(new, "tasks") == docs.tasks_table()
    assert docs.update(new) == new


@pytest.fixture
def example_module():
    """examples/my_controller.py, imported from its file; unregistered afterwards."""
    spec = importlib.util.spec_from_file_location("my_controller", ROOT / "examples" / "my_controller.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["my_controller"] = module  # dataclasses resolve annotations through sys.modules
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        registry._REGISTRY.pop("my_controller", None)
        sys.modules.pop("my_controller", None)


def test_example_controller_registers_and_runs(example_module):
    assert "my_controller" in controllers.available()
    ctrl = controllers.make("my_controller", gain=0.5)
    assert ctrl.config.gain == 0.5 and isinstance(ctrl, example_module.FollowGrasped)
    with pytest.raises(ValueError, match="max_step"):
        controllers.make("my_controller", gian=0.5)
    env = dirigid_suite.load("rope", "matching_zig_path", task_kwargs={"random": 0})
    seen = []
    result = run_episode(env, controllers.make("my_controller", max_step=0.004), steps=5,
                         observers=(lambda before, action, after, info: seen.append(before["gripper_pos"]),))
    start = seen[0]
    assert result.steps == 5
    moved = np.linalg.norm(env.task.get_observation(env.physics)["gripper_pos"] - start, axis=1)
    assert np.all(moved > 1e-3) and np.all(moved <= 5 * 0.004 + 1e-6)
    assert result.metrics["task_error"][-1] < result.metrics["task_error"][0]
    assert "my_controller" not in docs.controllers_table()  # only the package's own are documented


def test_ci_runs_the_readme_commands():
    """The two commands a new machine needs are the ones CI runs, word for word."""
    import pathlib
    import re

    root = pathlib.Path(__file__).resolve().parents[1]
    blocks = re.findall(r"```bash\n(.*?)\n```", (root / "README.md").read_text(), flags=re.S)
    install, test = blocks[0].strip(), blocks[1].strip()
    ci = (root / ".ci" / "run").read_text()
    assert install in ci and test in ci
    assert install.startswith("pip install") and "--rrd" in install and test.startswith("python -m pytest")


def test_the_models_example_runs():
    """The README's "Using the models" snippet, run on a real state."""
    import pathlib
    import re

    import numpy as np

    import dirigid_suite

    text = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = text.split("## Using the models", 1)[1]
    code = re.search(r"```python\n(.*?)\n```", section, flags=re.S).group(1)
    env = dirigid_suite.load("rope", "wrapping_cylinder", task_kwargs={"random": 0})
    ns = {"env": env, "ts": env.reset(), "dq": np.zeros(12), "dqs": np.zeros((3, 12))}
    exec(code, ns)
    assert ns["dp"].shape == (30, 3) and ns["dps"].shape == (3, 30, 3) and ns["J"].shape == (90, 12)


def _readme_commands() -> list[str]:
    """The ``dirigid`` commands of the README's bash blocks (continuations joined, comments cut);
    not ``pip``, ``pytest`` (their own tests) nor ``rerun`` (it opens the viewer)."""
    import re

    commands = []
    for block in re.findall(r"```bash\n(.*?)\n```", README.read_text(), flags=re.S):
        for line in block.replace("\\\n", " ").splitlines():
            for part in line.split("  #", 1)[0].split("&&"):
                if part.strip().startswith("dirigid "):
                    commands.append(" ".join(part.split()))
    return commands


@pytest.mark.slow
def test_every_readme_command_runs_headless_without_a_warning(tmp_path):
    """Each README command, as written, with no display and no MUJOCO_GL: exit 0 and not one warning
    on stderr (a GLFW "DISPLAY is missing", a SceneWarning, a RuntimeWarning ...)."""
    import os
    import shlex
    import shutil
    import subprocess

    commands = _readme_commands()
    assert any(c.startswith("dirigid reproduce") for c in commands) and len(commands) >= 6
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")}
    exe = shutil.which("dirigid")
    assert exe is not None, "the dirigid command is not installed (pip install -e .)"
    for command in commands:
        done = subprocess.run([exe, *shlex.split(command)[1:]], cwd=tmp_path, env=env, capture_output=True,
                              text=True, timeout=900)
        assert done.returncode == 0, f"{command}\n{done.stderr[-2000:]}"
        assert "warning" not in done.stderr.lower(), f"{command}\n{done.stderr[-2000:]}"
    assert (tmp_path / "reproduce" / "REPORT.md").exists() and (tmp_path / "compare" / "results.csv").exists()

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

Step convention: ``metrics[k]`` of a run is the state after ``k + 1`` control steps, at time
``(k + 1) * dt``; "step n" below counts control steps done.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import pathlib
import platform
import sys
import time

import numpy as np

import controllers
import dirigid_suite
from dirigid_suite.rollout import run_episode

STRETCH_TASKS = (("rope", "wrapping_cylinder"), ("cloth", "passing_single_pole"))
PERF_TASKS = (("rope", "matching_zig_path"), ("cloth", "covering_two_cylinders"))
# The column order of the paper's Tables I and II.
CONTROL_TASKS = (STRETCH_TASKS[0], PERF_TASKS[0], STRETCH_TASKS[1], PERF_TASKS[1])
BENCH_CONTROLLERS = ("benchmark", "dirigid", "dirigid_pgd")
AUTHORS_D_MAX = 0.002  # the step bound of the authors' parameter files [m per control step]
QUICK_STEPS = 4
BENCH_STATES = 100
QUICK_BENCH_STATES = 5

# Table I (s per call, desktop i7) and the "# evals" row of Table II, in CONTROL_TASKS order. Table
# I's column labels did not survive the paper's text; they are taken to be Table II's.
PAPER_TABLE_I_S = {
    "benchmark": dict(zip([f"{d}.{t}" for d, t in CONTROL_TASKS], (0.0055, 0.0054, 0.0153, 0.0037), strict=True)),
    "new_method": dict(zip([f"{d}.{t}" for d, t in CONTROL_TASKS], (0.0342, 0.0834, 0.2363, 0.1008), strict=True)),
}
PAPER_MODEL_EVALS = dict(zip([f"{d}.{t}" for d, t in CONTROL_TASKS], (50.72, 143.5, 83.81, 63.32), strict=True))


@dataclasses.dataclass(frozen=True)
class Variant:
    """A controller as run in an experiment: a label, a registry name and its overrides."""

    label: str
    controller: str
    overrides: tuple[tuple[str, float], ...] = ()
    color: str = "tab:blue"

    def make(self):
        return controllers.make(self.controller, **dict(self.overrides))

    def record(self) -> dict:
        return {"controller": self.controller, "overrides": dict(self.overrides)}


BENCHMARK = Variant("benchmark", "benchmark", (), "tab:red")
STRETCH_VARIANTS = {
    # Fig. 7a: benchmark red, new method (s_s = 0.4) blue.
    "rope": (BENCHMARK, Variant("dirigid s_s=0.4", "dirigid", (("s_s", 0.4),), "tab:blue")),
    # Fig. 7b: benchmark purple; s_s = 0.4 blue, 0.6 red, 0.8 yellow.
    "cloth": (
        dataclasses.replace(BENCHMARK, color="tab:purple"),
        Variant("dirigid s_s=0.4", "dirigid", (("s_s", 0.4),), "tab:blue"),
        Variant("dirigid s_s=0.6", "dirigid", (("s_s", 0.6),), "tab:red"),
        Variant("dirigid s_s=0.8", "dirigid", (("s_s", 0.8),), "goldenrod"),
    ),
}
PERF_VARIANTS = (BENCHMARK, Variant("dirigid", "dirigid", (), "tab:blue"))
# Free camera per task (azimuth, elevation [deg], distance [m]), looking at the start scene's centre.
CAMERAS = {
    "rope.matching_zig_path": (160.0, -65.0, 1.1),
    "cloth.covering_two_cylinders": (135.0, -35.0, 1.2),
}


# ------------------------------------------------------------------------------------------- helpers


class Progress:
    """Steps done of one run on stderr: redrawn in place on a terminal, a few lines otherwise."""

    def __init__(self, label: str, total: int, stream=None):
        self.label, self.total = label, max(int(total), 1)
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty()
        self.started = None  # at the first step, so that the reset does not count in the rate

    def __call__(self, done: int) -> None:
        if self.started is None:
            self.started = time.perf_counter()
        every = 10 if self.tty else max(self.total // 4, 1)
        if done % every and done != self.total:
            return
        rate = (done - 1) / max(time.perf_counter() - self.started, 1e-9)
        self.stream.write(f"\r{self.label}: {done}/{self.total} steps ({rate:.1f} steps/s)"
                          + ("" if self.tty else "\n"))
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")


def _log(msg: str) -> None:
    sys.stderr.write(msg + "\n")
    sys.stderr.flush()


def _clean(x):
    """JSON-safe copy: numpy scalars and arrays to Python, non-finite floats to ``None``."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    return x


def _write_json(data: dict, path: pathlib.Path) -> dict:
    data = _clean(data)
    path.write_text(json.dumps(data, indent=1) + "\n")
    return data


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


class Watched:
    """A controller wrapped to record, call by call, what ``run_episode`` does not: the stretch ratio
    it saw, whether a stretching cone was in its problem and whether one was binding, and its status.
    ``on_reset`` runs right after the episode's reset (the start frame is taken there)."""

    def __init__(self, inner, scene_gamma_s: float | None = None, on_reset=None):
        self.inner, self.on_reset = inner, on_reset
        self.gamma_seen, self.cone_binding, self.statuses = [], [], []
        self.gamma_s = scene_gamma_s

    @property
    def name(self) -> str:
        return self.inner.name

    @property
    def last_info(self):
        return self.inner.last_info

    def reset(self, scene) -> None:
        self.inner.reset(scene)
        self.gamma_s = scene.gamma_s
        if self.on_reset is not None:
            self.on_reset()

    def __call__(self, observation: dict) -> np.ndarray:
        self.gamma_seen.append(float(observation["stretch_ratio"]))
        action = self.inner(observation)
        info = self.inner.last_info
        self.cone_binding.append(any(n.startswith("cone") for n in info.active_constraints))
        self.statuses.append(info.status)
        return action


def _load(domain: str, task: str, seed: int, d_max: float | None):
    kwargs = {"random": seed, "terminate_on_tear": False}
    if d_max is not None:
        kwargs["d_max"] = d_max
    return dirigid_suite.load(domain, task, task_kwargs=kwargs)


def _run(env, variant: Variant, steps: int, label: str, seed: int, on_reset=None):
    watched = Watched(variant.make(), on_reset=on_reset)
    progress = Progress(label, steps)
    result = run_episode(env, watched, steps=steps, on_step=progress, seed=seed)
    progress.close()
    return result, watched


def _status_counts(statuses) -> dict[str, int]:
    names, counts = np.unique(np.asarray(statuses, dtype=str), return_counts=True)
    return {str(k): int(v) for k, v in zip(names, counts, strict=True)}


def _first(mask) -> int | None:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if len(idx) else None


# ---------------------------------------------------------------------------------- Fig. 7: stretch


def stretch_record(result, watched: Watched, scene, variant: Variant) -> dict:
    """Headline numbers and series of one stretching run."""
    m, dt = result.metrics, scene.dt
    gamma, strain = m["stretch_ratio"], m["max_edge_strain"]
    torn_at = _first(strain > scene.tear_strain)
    above = gamma > scene.gamma_s
    rec = {
        **variant.record(),
        "steps": result.steps,
        "max_stretch_ratio": float(gamma.max()),
        "final_stretch_ratio": float(gamma[-1]),
        "steps_above_gamma_s": int(above.sum()),
        "first_step_above_gamma_s": None if _first(above) is None else _first(above) + 1,
        "max_edge_strain": float(strain.max()),
        "torn": torn_at is not None,
        "first_torn_step": None if torn_at is None else torn_at + 1,
        "first_torn_time_s": None if torn_at is None else (torn_at + 1) * dt,
        "max_penetration_m": float(m["max_penetration"].max()),
        "final_task_error_m": float(m["task_error"][-1]),
        "mean_solve_time_ms": 1e3 * float(m["solve_time_s"].mean()),
        "solver_failures": int(watched.last_info.failures),
        "status_counts": _status_counts(watched.statuses),
        "unstable": bool(result.unstable),
        "cone_first_active_step": None,
        "cone_active_steps": None,
        "cone_binding_steps": None,
        "max_stretch_ratio_after_cone": None,
    }
    if variant.controller.startswith("dirigid"):
        seen = np.asarray(watched.gamma_seen)
        on = seen > scene.gamma_s  # the cone enters the problem when the observed gamma exceeds gamma_s
        k = _first(on)
        rec["cone_active_steps"] = int(on.sum())
        rec["cone_binding_steps"] = int(np.sum(watched.cone_binding))
        if k is not None:
            rec["cone_first_active_step"] = k  # steps done before the first call with a cone
            rec["max_stretch_ratio_after_cone"] = float(max(seen[k], gamma[k:].max()))
    rec["series"] = {"time_s": (np.arange(result.steps) + 1) * dt, "stretch_ratio": gamma,
                     "max_edge_strain": strain}
    return rec


def plot_stretching(task_rec: dict, variants, title: str, path: pathlib.Path) -> None:
    """Gamma (top) and largest edge strain (bottom) against time, thresholds drawn."""
    plt = _pyplot()
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8.5, 6.4), sharex=True, layout="constrained",
                                  gridspec_kw={"height_ratios": (2.2, 1.0)})
    for v in variants:
        run = task_rec["runs"][v.label]
        s = run["series"]
        t = np.asarray(s["time_s"], float)
        ax.plot(t, s["stretch_ratio"], color=v.color, lw=1.3, label=v.label)
        ax2.plot(t, s["max_edge_strain"], color=v.color, lw=1.0)
        if run["torn"]:
            k = run["first_torn_step"] - 1
            ax.plot(t[k], s["stretch_ratio"][k], "x", color=v.color, ms=9, mew=2)
            ax2.plot(t[k], s["max_edge_strain"][k], "x", color=v.color, ms=9, mew=2)
    gs, tear = task_rec["gamma_s"], task_rec["tear_strain"]
    for a in (ax, ax2):
        a.axhline(tear, color="k", ls=":", lw=1.0, label=f"tear strain {tear:g} (edge strain)")
        a.grid(alpha=0.3)
    ax.axhline(gs, color="0.4", ls="--", lw=1.0, label=f"gamma_s = {gs:g}")
    ax.set_ylabel("stretching ratio gamma")
    ax2.set_ylabel("max edge strain")
    ax2.set_xlabel("time [s]")
    ax.set_title(title + "  (x: first tear)")
    ax.legend(loc="upper left", fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ``key -> (d_max override or None for the task's own, label, PNG suffix)``
STRETCH_CONFIGURATIONS = {
    "task_d_max": (None, "task step bound", ""),
    "authors_d_max_0.002": (AUTHORS_D_MAX, "authors' step bound", "_dmax0.002"),
}


def stretching(out_dir, quick: bool = False, seed: int = 0) -> dict:
    """Fig. 7: gamma against time for the benchmark and the new controller, torn or not; writes
    ``stretching.json`` and ``stretching_{rope,cloth}[_dmax0.002].png`` into ``out_dir``."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    configs = {}
    for key, (d_max, label, suffix) in STRETCH_CONFIGURATIONS.items():
        tasks = {}
        for domain, task in STRETCH_TASKS:
            name = f"{domain}.{task}"
            variants = STRETCH_VARIANTS[domain]
            runs = {}
            for v in variants:
                env = _load(domain, task, seed, d_max)
                steps = QUICK_STEPS if quick else env.task.time_limit_steps
                result, watched = _run(env, v, steps, f"[{key}] {name} {v.label}", seed)
                runs[v.label] = stretch_record(result, watched, env.task.scene, v)
            scene = env.task.scene
            tasks[name] = {"gamma_s": scene.gamma_s, "tear_strain": scene.tear_strain, "d_max": scene.d_max,
                           "dt_s": scene.dt, "steps": steps, "runs": runs}
            png = out / f"stretching_{domain}{suffix}.png"
            plot_stretching(tasks[name], variants, f"{name}: {label} d_max = {scene.d_max:g} m per step", png)
            tasks[name]["png"] = png.name
        configs[key] = {"label": label, "d_max_override": d_max, "tasks": tasks}
    data = {
        "experiment": "stretching (paper Fig. 7)",
        "seed": seed,
        "quick": quick,
        "terminate_on_tear": False,
        "torn_definition": "largest edge length / rest length above the object's tear_strain",
        "cone_definition": "the dirigid stretching cone is in the problem when the observed gamma > gamma_s; "
                           "cone_first_active_step counts the steps done before the first such call",
        "configurations": configs,
    }
    return _write_json(data, out / "stretching.json")


def stretching_table(data: dict) -> str:
    rows = [("configuration", "task", "controller", "max gamma", "steps>gs", "torn (step)", "max gamma after cone",
             "max strain", "max pen mm", "final err m", "solve ms", "fail")]
    for key, cfg in data["configurations"].items():
        for name, task in cfg["tasks"].items():
            for label, r in task["runs"].items():
                after = r["max_stretch_ratio_after_cone"]
                rows.append((
                    key, name, label, f"{r['max_stretch_ratio']:.4f}",
                    f"{r['steps_above_gamma_s']}/{r['steps']}",
                    f"yes ({r['first_torn_step']})" if r["torn"] else "no",
                    "-" if after is None else f"{after:.4f} (from {r['cone_first_active_step']})",
                    f"{r['max_edge_strain']:.4f}", f"{1e3 * r['max_penetration_m']:.1f}",
                    f"{r['final_task_error_m']:.3f}", f"{r['mean_solve_time_ms']:.1f}", str(r["solver_failures"]),
                ))
    return format_table(rows)


def format_table(rows) -> str:
    widths = [max(len(str(r[i])) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


# ------------------------------------------------------------------------ Fig. 8, 9: task performance


def _scene_center(env) -> np.ndarray:
    """Centre of the bounding box of the object (current state) and the goal points."""
    pts = np.asarray(env.physics.data.flexvert_xpos, float)
    targets = env.task.scene.targets
    if len(targets):
        pts = np.concatenate([pts, targets])
    return 0.5 * (pts.min(axis=0) + pts.max(axis=0))


_RENDER = {"backend": None}  # "mujoco" or "matplotlib" once known: a failed GL context is not retried


def render_frame(env, view: tuple[float, float, float], lookat, size=(480, 640)) -> np.ndarray:
    """An RGB frame of the current state from a free camera (azimuth, elevation [deg], distance [m])
    looking at ``lookat``, goal points drawn as red dots.

    Falls back to a matplotlib 3D scatter of the points, goal and obstacle outlines where MuJoCo
    cannot render (no OpenGL context)."""
    if _RENDER["backend"] != "matplotlib":
        try:
            img = _render_mujoco(env, view, lookat, size)
            _RENDER["backend"] = "mujoco"
            return img
        except Exception as exc:  # no GL context on this machine: draw the state instead
            _log(f"MuJoCo rendering unavailable ({type(exc).__name__}: {exc}); drawing 3D scatters instead")
            _RENDER["backend"] = "matplotlib"
    return _render_scatter(env, view, lookat, size)


def _render_mujoco(env, view, lookat, size) -> np.ndarray:
    import mujoco

    model, data = env.physics.model.ptr, env.physics.data.ptr
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.azimuth, cam.elevation, cam.distance = view
    cam.lookat[:] = lookat
    renderer = mujoco.Renderer(model, *size)
    try:
        renderer.update_scene(data, camera=cam)
        scn = renderer.scene
        for p in env.task.scene.targets:
            if scn.ngeom >= scn.maxgeom:
                break
            mujoco.mjv_initGeom(scn.geoms[scn.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.006, 0, 0]),
                                np.asarray(p, float), np.eye(3).ravel(), np.array([0.9, 0.1, 0.1, 1.0], np.float32))
            scn.ngeom += 1
        return renderer.render().copy()
    finally:
        renderer.close()


def _obstacle_outline(ob, n: int = 24) -> list[np.ndarray]:
    """Polylines (k, 3) outlining an obstacle (world frame); nothing for half-spaces."""
    q = np.asarray(ob.quat, float)
    w, x, y, z = q / np.linalg.norm(q)
    rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    a = np.linspace(0, 2 * np.pi, n)
    lines = []
    if ob.kind == "box":
        hx, hy, hz = ob.size
        sq = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy]])
        for zz in (-hz, hz):
            lines.append(np.column_stack([sq, np.full(5, zz)]))
        for cx, cy in sq[:4]:
            lines.append(np.array([[cx, cy, -hz], [cx, cy, hz]]))
    elif ob.kind in ("cylinder", "capsule"):
        r, h = ob.size
        for zz in (-h, h):
            lines.append(np.column_stack([r * np.cos(a), r * np.sin(a), np.full(n, zz)]))
        for t in np.linspace(0, 2 * np.pi, 8, endpoint=False):
            lines.append(np.array([[r * np.cos(t), r * np.sin(t), -h], [r * np.cos(t), r * np.sin(t), h]]))
    elif ob.kind == "sphere":
        r = ob.size[0]
        lines += [np.column_stack([r * np.cos(a), r * np.sin(a), 0 * a]),
                  np.column_stack([r * np.cos(a), 0 * a, r * np.sin(a)])]
    return [np.asarray(ob.pos, float) + line @ rot.T for line in lines]


def _render_scatter(env, view, lookat, size) -> np.ndarray:
    plt = _pyplot()
    h, w = size
    fig = plt.figure(figsize=(w / 100, h / 100), dpi=100)
    ax = fig.add_subplot(projection="3d")
    pts = np.asarray(env.physics.data.flexvert_xpos, float)
    ax.scatter(*pts.T, s=6, color="tab:blue")
    targets = env.task.scene.targets
    if len(targets):
        ax.scatter(*np.asarray(targets).T, s=4, color="tab:red")
    for ob in env.task.scene.obstacles:
        for line in _obstacle_outline(ob):
            ax.plot(*line.T, color="0.5", lw=0.7)
    half = 0.4 * view[2]
    c = np.asarray(lookat, float)
    ax.set(xlim=(c[0] - half, c[0] + half), ylim=(c[1] - half, c[1] + half), zlim=(c[2] - half, c[2] + half))
    ax.view_init(elev=-view[1], azim=view[0] + 180.0)
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return img


def perf_record(result, watched: Watched, scene, variant: Variant) -> dict:
    m, dt = result.metrics, scene.dt
    err = m["task_error"]
    reached = _first(err <= scene.success_threshold)
    return {
        **variant.record(),
        "steps": result.steps,
        "initial_task_error_m": None,  # filled from the reset state by the caller
        "final_task_error_m": float(err[-1]),
        "min_task_error_m": float(err.min()),
        "success": bool(result.success),
        "first_success_step": None if reached is None else reached + 1,
        "first_success_time_s": None if reached is None else (reached + 1) * dt,
        "steps_at_or_below_threshold": int(np.sum(err <= scene.success_threshold)),
        "max_stretch_ratio": float(m["stretch_ratio"].max()),
        "torn": bool(np.any(m["max_edge_strain"] > scene.tear_strain)),
        "max_penetration_m": float(m["max_penetration"].max()),
        "mean_solve_time_ms": 1e3 * float(m["solve_time_s"].mean()),
        "solver_failures": int(watched.last_info.failures),
        "status_counts": _status_counts(watched.statuses),
        "series": {"time_s": (np.arange(result.steps) + 1) * dt, "task_error": err},
    }


def plot_task_error(task_rec: dict, name: str, path: pathlib.Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.2), layout="constrained")
    for v in PERF_VARIANTS:
        run = task_rec["runs"][v.label]
        t = np.concatenate([[0.0], np.asarray(run["series"]["time_s"], float)])
        err = np.concatenate([[run["initial_task_error_m"]], run["series"]["task_error"]])
        ax.plot(t, err, color=v.color, lw=1.3, label=f"{v.label} (final {run['final_task_error_m']:.3f} m)")
        if run["first_success_step"] is not None:
            k = run["first_success_step"]
            ax.axvline(t[k], color=v.color, ls=":", lw=1.0)
    ax.axhline(task_rec["success_threshold"], color="0.4", ls="--", lw=1.0,
               label=f"success threshold {task_rec['success_threshold']:g} m")
    ax.set(xlabel="time [s]", ylabel="task error [m]", title=f"{name}: task error (dotted: success reached)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_frames(frames: dict, name: str, path: pathlib.Path) -> None:
    """``frames[label] = (start, end)`` as a grid: a row per controller."""
    plt = _pyplot()
    n = len(frames)
    fig, axes = plt.subplots(n, 2, figsize=(9, 3.5 * n), layout="constrained", squeeze=False)
    for row, (label, (start, end)) in enumerate(frames.items()):
        for col, (img, when) in enumerate(((start, "start"), (end, "end"))):
            axes[row, col].imshow(img)
            axes[row, col].set_title(f"{label}: {when}", fontsize=10)
            axes[row, col].axis("off")
    fig.suptitle(f"{name} (red: goal points)")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def task_performance(out_dir, quick: bool = False, seed: int = 0) -> dict:
    """Fig. 8, 9: task error against time, success, and start and end frames of both controllers;
    writes ``task_performance.json``, ``task_performance_{rope,cloth}.png`` (error),
    ``task_performance_{rope,cloth}_frames.png`` and the single frames under ``frames/``."""
    plt = _pyplot()
    out = pathlib.Path(out_dir)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    size = (240, 320) if quick else (480, 640)
    tasks = {}
    for domain, task in PERF_TASKS:
        name = f"{domain}.{task}"
        runs, frames = {}, {}
        for v in PERF_VARIANTS:
            env = _load(domain, task, seed, None)
            steps = QUICK_STEPS if quick else env.task.time_limit_steps
            start = {}

            def at_reset(env=env, start=start, view=CAMERAS[name]):
                start["center"] = _scene_center(env)
                start["task_error"] = float(env.task.observation_values(env.physics)["task_error"])
                start["frame"] = render_frame(env, view, start["center"], size)

            result, watched = _run(env, v, steps, f"{name} {v.label}", seed, on_reset=at_reset)
            end = render_frame(env, CAMERAS[name], start["center"], size)
            rec = perf_record(result, watched, env.task.scene, v)
            rec["initial_task_error_m"] = start["task_error"]
            tag = f"{name.replace('.', '_')}_{v.controller}"
            for when, img in (("start", start["frame"]), ("end", end)):
                plt.imsave(out / "frames" / f"{tag}_{when}.png", img)
                rec[f"{when}_frame"] = f"frames/{tag}_{when}.png"
            runs[v.label] = rec
            frames[v.label] = (start["frame"], end)
        scene = env.task.scene
        b, d = runs[PERF_VARIANTS[0].label], runs[PERF_VARIANTS[1].label]
        tasks[name] = {
            "success_threshold": scene.success_threshold, "d_max": scene.d_max, "dt_s": scene.dt, "steps": steps,
            "camera": dict(zip(("azimuth_deg", "elevation_deg", "distance_m"), CAMERAS[name], strict=True)),
            "runs": runs,
            "final_error_ratio_dirigid_over_benchmark": (d["final_task_error_m"] / b["final_task_error_m"]
                                                         if b["final_task_error_m"] > 0 else None),
            "png": f"task_performance_{domain}.png", "frames_png": f"task_performance_{domain}_frames.png",
        }
        plot_task_error(tasks[name], name, out / tasks[name]["png"])
        plot_frames(frames, name, out / tasks[name]["frames_png"])
    data = {"experiment": "task performance (paper Fig. 8, 9)", "seed": seed, "quick": quick,
            "success_definition": "task error <= the task's success_threshold",
            "frame_renderer": _RENDER["backend"], "tasks": tasks}
    return _write_json(data, out / "task_performance.json")


def task_performance_table(data: dict) -> str:
    rows = [("task", "controller", "initial err m", "final err m", "min err m", "success", "reached at step",
             "steps <= thr", "max gamma", "torn", "max pen mm", "solve ms", "ratio d/b")]
    for name, task in data["tasks"].items():
        ratio = task["final_error_ratio_dirigid_over_benchmark"]
        for label, r in task["runs"].items():
            rows.append((
                name, label, f"{r['initial_task_error_m']:.3f}", f"{r['final_task_error_m']:.4f}",
                f"{r['min_task_error_m']:.4f}", "yes" if r["success"] else "no",
                "-" if r["first_success_step"] is None else str(r["first_success_step"]),
                f"{r['steps_at_or_below_threshold']}/{r['steps']}", f"{r['max_stretch_ratio']:.4f}",
                "yes" if r["torn"] else "no",
                f"{1e3 * r['max_penetration_m']:.1f}", f"{r['mean_solve_time_ms']:.1f}",
                "-" if ratio is None or r["controller"] == "benchmark" else f"{ratio:.3f}",
            ))
    return format_table(rows)


# ------------------------------------------------------------------------- Table I: controller timing


def record_states(domain: str, task: str, n: int, seed: int) -> tuple:
    """The task's scene and ``n`` observations of a benchmark rollout (the reset state first)."""
    env = dirigid_suite.load(domain, task, task_kwargs={"random": seed, "terminate_on_tear": False,
                                                          "time_limit_steps": 10**9})
    ctrl = controllers.make("benchmark")
    ts = env.reset()
    ctrl.reset(env.task.scene)
    states = [ts.observation]
    while len(states) < n:
        ts = env.step(ctrl(ts.observation))
        states.append(ts.observation)
    return env.task.scene, states


def _copy(obs: dict) -> dict:
    return {k: np.array(v, copy=True) for k, v in obs.items()}


def time_controllers(scene, states, names=BENCH_CONTROLLERS) -> dict:
    """Per controller: wall time [ms] and model evaluations of each call on ``states``, replayed in
    order by every controller (each keeps its own warm start); the order of the controllers is
    rotated state by state."""
    ctrls = {}
    for name in names:
        c = controllers.make(name)
        c.reset(scene)
        c(_copy(states[0]))  # build and warm caches outside the timing
        c.reset(scene)
        ctrls[name] = c
    samples = {n: {"wall_ms": [], "solve_ms": [], "model_evals": [], "iterations": [], "status": []} for n in names}
    for t, obs in enumerate(states):
        for j in range(len(names)):
            name = names[(j + t) % len(names)]
            c, arg = ctrls[name], _copy(obs)
            t0 = time.perf_counter()
            c(arg)
            wall = time.perf_counter() - t0
            s, info = samples[name], c.last_info
            s["wall_ms"].append(1e3 * wall)
            s["solve_ms"].append(1e3 * info.solve_time_s)
            s["model_evals"].append(info.model_evals)
            s["iterations"].append(info.iterations)
            s["status"].append(info.status)
    out = {}
    for name, s in samples.items():
        wall = np.asarray(s["wall_ms"])
        out[name] = {
            "calls": len(wall), "mean_ms": float(wall.mean()), "p95_ms": float(np.percentile(wall, 95)),
            "median_ms": float(np.median(wall)), "max_ms": float(wall.max()),
            "mean_solve_time_ms": float(np.mean(s["solve_ms"])),
            "mean_model_evals": float(np.mean(s["model_evals"])),
            "mean_iterations": float(np.mean(s["iterations"])),
            "failures": int(ctrls[name].last_info.failures),
            "status_counts": _status_counts(s["status"]),
        }
    return out


def plot_bench(tasks: dict, path: pathlib.Path) -> None:
    plt = _pyplot()
    names = list(tasks)
    fig, ax = plt.subplots(figsize=(9, 4.2), layout="constrained")
    width = 0.8 / (len(BENCH_CONTROLLERS) + 2)
    x = np.arange(len(names))
    colors = {"benchmark": "tab:red", "dirigid": "tab:blue", "dirigid_pgd": "tab:green"}
    for j, c in enumerate(BENCH_CONTROLLERS):
        mean = [tasks[n]["controllers"][c]["mean_ms"] for n in names]
        p95 = [tasks[n]["controllers"][c]["p95_ms"] for n in names]
        ax.bar(x + j * width, mean, width, color=colors[c], label=f"{c} (bar: mean)")
        ax.plot(x + j * width, p95, "k_", ms=12, mew=1.5, label="p95" if j == 0 else None)
    k = len(BENCH_CONTROLLERS)
    for j, (key, color) in enumerate((("benchmark", "#f0b0b0"), ("new_method", "0.7"))):
        paper = [1e3 * PAPER_TABLE_I_S[key][n] for n in names]
        ax.bar(x + (k + j) * width, paper, width, color=color, label=f"paper, {key.replace('_', ' ')} (i7)")
    ax.set_xticks(x + width * (k + 1) / 2, names, fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("time per controller call [ms]")
    ax.set_title("controller time per call (Table I)")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def bench_controllers(out_dir, quick: bool = False, seed: int = 0, states: int | None = None) -> dict:
    """Table I: time per call of the three controllers on the same recorded states of the four
    control tasks; writes ``bench_controllers.json`` and ``bench_controllers.png``."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n = states if states is not None else (QUICK_BENCH_STATES if quick else BENCH_STATES)
    tasks = {}
    for domain, task in CONTROL_TASKS:
        name = f"{domain}.{task}"
        _log(f"{name}: recording {n} states of a benchmark rollout")
        scene, recorded = record_states(domain, task, n, seed)
        _log(f"{name}: timing {', '.join(BENCH_CONTROLLERS)} on them")
        per = time_controllers(scene, recorded)
        bm = per["benchmark"]
        tasks[name] = {
            "states": n, "d_max": scene.d_max, "controllers": per,
            "ratio_mean_dirigid_over_benchmark": per["dirigid"]["mean_ms"] / bm["mean_ms"],
            "ratio_mean_dirigid_pgd_over_benchmark": per["dirigid_pgd"]["mean_ms"] / bm["mean_ms"],
            "ratio_p95_dirigid_over_benchmark": per["dirigid"]["p95_ms"] / bm["p95_ms"],
            "paper_ms": {"benchmark": 1e3 * PAPER_TABLE_I_S["benchmark"][name],
                         "new_method": 1e3 * PAPER_TABLE_I_S["new_method"][name]},
            "paper_ratio_new_over_benchmark": PAPER_TABLE_I_S["new_method"][name] / PAPER_TABLE_I_S["benchmark"][name],
            "paper_mean_model_evals_new_method": PAPER_MODEL_EVALS[name],
        }
    data = {
        "experiment": "controller time per call (paper Table I)", "seed": seed, "quick": quick,
        "method": "one benchmark rollout per task recorded; every controller called on every recorded state, "
                  "in order, the controllers' order rotated state by state; wall time of the call",
        "machine": {"processor": platform.processor() or platform.machine(), "cpu_count": os.cpu_count(),
                    "python": platform.python_version(),
                    "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS")},
        "paper_machine": "desktop i7 (paper Section V-E)",
        "tasks": tasks,
    }
    data = _write_json(data, out / "bench_controllers.json")
    plot_bench(data["tasks"], out / "bench_controllers.png")
    return data


def bench_table(data: dict) -> str:
    rows = [("task", "controller", "mean ms", "p95 ms", "median ms", "model evals", "iters", "fail",
             "ratio/bm", "paper ms", "paper evals")]
    for name, task in data["tasks"].items():
        bm = task["controllers"]["benchmark"]["mean_ms"]
        for c, r in task["controllers"].items():
            paper = task["paper_ms"]["benchmark" if c == "benchmark" else "new_method"]
            rows.append((name, c, f"{r['mean_ms']:.2f}", f"{r['p95_ms']:.2f}", f"{r['median_ms']:.2f}",
                         f"{r['mean_model_evals']:.1f}", f"{r['mean_iterations']:.1f}", str(r["failures"]),
                         f"{r['mean_ms'] / bm:.1f}", f"{paper:.1f}",
                         "-" if c == "benchmark" else f"{task['paper_mean_model_evals_new_method']:.1f}"))
    return format_table(rows)

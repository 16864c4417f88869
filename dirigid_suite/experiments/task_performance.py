"""Fig. 8 and 9 of the paper: task performance of the benchmark and the new controller.

:func:`task_performance` runs ``rope.matching_zig_path`` and ``cloth.covering_two_cylinders``: task
error against time, success, and rendered start and end configurations (:func:`render_frame`, MuJoCo
or a matplotlib fallback); :func:`task_performance_table` prints its result.
"""

from __future__ import annotations

import pathlib

import numpy as np

from dirigid_suite.experiments import figures, progress
from dirigid_suite.experiments.instruments import Watched
from dirigid_suite.experiments.io import write_json
from dirigid_suite.experiments.paper_common import (
    BENCHMARK,
    PAPER_QUICK_STEPS,
    PERF_TASKS,
    Variant,
    first_index,
    format_table,
    load_task,
    run_variant,
    status_counts,
)

PERF_VARIANTS = (BENCHMARK, Variant("dirigid", "dirigid", (), "tab:blue"))
# Free camera per task (azimuth, elevation [deg], distance [m]), looking at the start scene's centre.
CAMERAS = {
    "rope.matching_zig_path": (160.0, -65.0, 1.1),
    "cloth.covering_two_cylinders": (135.0, -35.0, 1.2),
}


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
            progress.note(f"MuJoCo rendering unavailable ({type(exc).__name__}: {exc}); drawing 3D scatters instead")
            _RENDER["backend"] = "matplotlib"
    return render_scatter(env, view, lookat, size)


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
    rot = ob.rotation()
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


def render_scatter(env, view: tuple[float, float, float], lookat, size=(480, 640)) -> np.ndarray:
    """An ``size`` = (H, W) RGB frame of the current state drawn by matplotlib (no OpenGL): the
    object's points, the goal points (red) and the obstacles' outlines, seen as :func:`render_frame`
    sees them."""
    h, w = size
    fig = figures.figure(w / 100, h / 100, layout=None, dpi=100)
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
    return figures.pixels(fig)


def perf_record(result, watched: Watched, scene, variant: Variant) -> dict:
    m, dt = result.metrics, scene.dt
    err = m["task_error"]
    reached = first_index(err <= scene.success_threshold)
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
        "status_counts": status_counts(watched.statuses),
        "series": {"time_s": (np.arange(result.steps) + 1) * dt, "task_error": err},
    }


def plot_task_error(task_rec: dict, name: str, path: pathlib.Path) -> None:
    fig, ax = figures.subplots(8, 4.2)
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


def plot_frames(frames: dict, name: str, path: pathlib.Path) -> None:
    """``frames[label] = (start, end)`` as a grid: a row per controller."""
    n = len(frames)
    fig, axes = figures.subplots(9, 3.5 * n, n, 2, squeeze=False)
    for row, (label, (start, end)) in enumerate(frames.items()):
        for col, (img, when) in enumerate(((start, "start"), (end, "end"))):
            axes[row, col].imshow(img)
            axes[row, col].set_title(f"{label}: {when}", fontsize=10)
            axes[row, col].axis("off")
    fig.suptitle(f"{name} (red: goal points)")
    fig.savefig(path, dpi=100)


def perf_run(domain: str, task: str, variant: Variant, seed: int, quick: bool, frames_dir: pathlib.Path, bar):
    """One controller on one task, its start and end frames written to ``frames_dir``; returns its
    record, the two frames and the environment."""
    name = f"{domain}.{task}"
    label = f"{name} {variant.label}"
    size = (240, 320) if quick else (480, 640)
    bar.set_postfix_str(f"{label}: building")
    env = load_task(domain, task, seed)
    steps = PAPER_QUICK_STEPS if quick else env.task.time_limit_steps
    start = {}

    def at_reset():
        start["center"] = _scene_center(env)
        start["task_error"] = float(env.task.observation_values(env.physics)["task_error"])
        start["frame"] = render_frame(env, CAMERAS[name], start["center"], size)

    result, watched = run_variant(env, variant, steps, label, seed, on_reset=at_reset)
    end = render_frame(env, CAMERAS[name], start["center"], size)
    rec = perf_record(result, watched, env.task.scene, variant)
    rec["initial_task_error_m"] = start["task_error"]
    tag = f"{name.replace('.', '_')}_{variant.controller}"
    for when, img in (("start", start["frame"]), ("end", end)):
        figures.save_image(frames_dir / f"{tag}_{when}.png", img)
        rec[f"{when}_frame"] = f"{frames_dir.name}/{tag}_{when}.png"
    bar.update()
    return rec, (start["frame"], end), env


def perf_task(domain: str, task: str, seed: int, quick: bool, out: pathlib.Path, bar) -> dict:
    """Both controllers on one task: the task's record, its error and frame figures written."""
    name = f"{domain}.{task}"
    runs, frames = {}, {}
    for v in PERF_VARIANTS:
        runs[v.label], frames[v.label], env = perf_run(domain, task, v, seed, quick, out / "frames", bar)
    scene, steps = env.task.scene, PAPER_QUICK_STEPS if quick else env.task.time_limit_steps
    b, d = runs[PERF_VARIANTS[0].label], runs[PERF_VARIANTS[1].label]
    rec = {
        "success_threshold": scene.success_threshold, "d_max": scene.d_max, "dt_s": scene.dt, "steps": steps,
        "camera": dict(zip(("azimuth_deg", "elevation_deg", "distance_m"), CAMERAS[name], strict=True)),
        "runs": runs,
        "final_error_ratio_dirigid_over_benchmark": (d["final_task_error_m"] / b["final_task_error_m"]
                                                     if b["final_task_error_m"] > 0 else None),
        "png": f"task_performance_{domain}.png", "frames_png": f"task_performance_{domain}_frames.png",
    }
    plot_task_error(rec, name, out / rec["png"])
    plot_frames(frames, name, out / rec["frames_png"])
    return rec


def task_performance(out_dir, quick: bool = False, seed: int = 0) -> dict:
    """Fig. 8, 9: task error against time, success, and start and end frames of both controllers;
    writes ``task_performance.json``, ``task_performance_{rope,cloth}.png`` (error),
    ``task_performance_{rope,cloth}_frames.png`` and the single frames under ``frames/``."""
    out = pathlib.Path(out_dir)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    with progress.bar(len(PERF_TASKS) * len(PERF_VARIANTS), "task performance (Fig. 8, 9)") as bar:
        tasks = {f"{d}.{t}": perf_task(d, t, seed, quick, out, bar) for d, t in PERF_TASKS}
    data = {"experiment": "task performance (paper Fig. 8, 9)", "seed": seed, "quick": quick,
            "success_definition": "task error <= the task's success_threshold",
            "frame_renderer": _RENDER["backend"], "tasks": tasks}
    return write_json(data, out / "task_performance.json")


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

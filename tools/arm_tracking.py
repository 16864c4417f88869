"""Tracking error of the arms on the pull-turn tasks under the scripted command.

Runs ``controllers.make("scripted")`` on ``rope.pull_turn`` and ``cloth.pull_turn`` with
``gripper="iiwa"`` for the whole episode and records, per step, the distance of each hand's grasp
site from its commanded target, the rotation error, the IK and simulation wall times. Writes
``arm_tracking.json`` (per task and script phase: mean and max in mm) and ``arm_tracking.png``
(tracking error vs time) into ``--out``.

    python tools/arm_tracking.py --out results/arm_tracking
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import controllers  # noqa: E402
import dirigid_suite  # noqa: E402
from dirigid_suite.arms import rotation_error  # noqa: E402

TASKS = (("rope", "pull_turn"), ("cloth", "pull_turn"))


def run(domain: str, task: str, seed: int = 0, steps: int | None = None) -> dict:
    """One scripted episode in arm mode; per-step records."""
    env = dirigid_suite.load(domain, task, task_kwargs={"random": seed, "gripper": "iiwa"})
    ctrl = controllers.make("scripted")
    ts = env.reset()
    ctrl.reset(env.task.scene)
    grippers, data = env.task.grippers, env.physics.data.ptr
    site = grippers._site
    rec = {"error_mm": [], "rotation_error_deg": [], "phase": [], "ik_ms": [], "step_ms": [], "speed_scale": []}
    n = steps or env.task.time_limit_steps
    for _ in range(n):
        phase = ctrl.phase
        action = ctrl(ts.observation)
        t0 = time.perf_counter()
        ts = env.step(action)
        rec["step_ms"].append((time.perf_counter() - t0) * 1e3)
        rec["ik_ms"].append(grippers.last_result.solve_time_s * 1e3)
        rec["speed_scale"].append(float(grippers.last_result.speed_scale.min()))
        rec["error_mm"].append((ts.observation["tracking_error"] * 1e3).tolist())
        _, target_rot = grippers.targets()
        rot = data.site_xmat[site].reshape(-1, 3, 3)
        rec["rotation_error_deg"].append(
            [float(np.degrees(np.linalg.norm(rotation_error(t, r)))) for t, r in zip(target_rot, rot, strict=True)]
        )
        rec["phase"].append(phase)
        if ts.last():
            break
    rec["ended"] = "torn" if bool(ts.observation["torn"]) else "unstable" if bool(ts.observation["unstable"]) else ""
    rec["reachable_steps"] = grippers.layout.reachable_steps
    return rec


def summarise(rec: dict) -> dict:
    err = np.asarray(rec["error_mm"]).max(axis=1)  # worst gripper per step
    rot = np.asarray(rec["rotation_error_deg"]).max(axis=1)
    phases = np.asarray(rec["phase"])

    def stats(mask) -> dict:
        return {"steps": int(mask.sum()), "mean_mm": float(err[mask].mean()), "max_mm": float(err[mask].max()),
                "mean_rotation_deg": float(rot[mask].mean()), "max_rotation_deg": float(rot[mask].max())}

    out = {"episode": stats(np.ones(len(err), bool)), "first_step_mm": float(err[0]),
           "phases": {p: stats(phases == p) for p in dict.fromkeys(rec["phase"])},
           "ik_ms_median": float(np.median(rec["ik_ms"])), "step_ms_median": float(np.median(rec["step_ms"])),
           "speed_limited_steps": int(np.sum(np.asarray(rec["speed_scale"]) < 1.0)), "ended": rec["ended"],
           "steps_run": len(err)}
    if rec["reachable_steps"] is not None:
        k = min(rec["reachable_steps"], len(err))
        out["reachable_part"] = {"steps": k, **{key: v for key, v in stats(np.arange(len(err)) < k).items()
                                                if key != "steps"}}
    return out


def plot(records: dict, path: pathlib.Path) -> None:
    fig, axes = plt.subplots(len(records), 1, figsize=(8, 3 * len(records)), squeeze=False)
    for ax, (name, rec) in zip(axes[:, 0], records.items(), strict=True):
        err = np.asarray(rec["error_mm"])
        t = 0.01 * np.arange(1, len(err) + 1)
        for g in range(err.shape[1]):
            ax.plot(t, err[:, g], lw=0.8, label=f"arm {g}")
        start = 0
        for p in dict.fromkeys(rec["phase"]):
            k = rec["phase"].count(p)
            ax.axvspan(0.01 * start, 0.01 * (start + k), alpha=0.08 * (1 + len(ax.patches) % 2), color="k", lw=0)
            ax.text(0.01 * (start + k / 2), 0.98, p, transform=ax.get_xaxis_transform(), ha="center", va="top",
                    fontsize=8)
            start += k
        if rec["reachable_steps"] is not None:
            ax.axvline(0.01 * rec["reachable_steps"], color="r", lw=0.8, ls="--", label="hand meets the table")
        ax.set_yscale("log")
        ax.set_ylabel("grasp-site error [mm]")
        ax.set_title(f"{name} (iiwa, scripted)")
        ax.legend(fontsize=8, loc="lower right")
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=pathlib.Path, help="output folder")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=None, help="steps per episode (default: the task's)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    records = {f"{d}.{t}": run(d, t, args.seed, args.steps) for d, t in TASKS}
    summary = {name: summarise(rec) for name, rec in records.items()}
    (args.out / "arm_tracking.json").write_text(json.dumps({"summary": summary, "records": records}, indent=1))
    plot(records, args.out / "arm_tracking.png")
    for name, s in summary.items():
        e = s["episode"]
        print(f"{name}: mean {e['mean_mm']:.3f} mm, max {e['max_mm']:.3f} mm over {s['steps_run']} steps; "
              f"IK {s['ik_ms_median']:.2f} ms, step {s['step_ms_median']:.1f} ms")
        for p, ps in s["phases"].items():
            print(f"  {p or '(after the script)'}: mean {ps['mean_mm']:.3f} mm, max {ps['max_mm']:.3f} mm, "
                  f"rotation max {ps['max_rotation_deg']:.2f} deg")
        if "reachable_part" in s:
            r = s["reachable_part"]
            print(f"  reachable part (first {r['steps']} steps): mean {r['mean_mm']:.3f} mm, max {r['max_mm']:.3f} mm")


if __name__ == "__main__":
    main()

"""What a recording draws besides per-step data: the static scene and entity styles, the blueprint,
and the line strips of a stretching cone."""

from __future__ import annotations

import json

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

_HALFSPACE_HALF = (2.0, 2.0, 0.005)  # [m] a halfspace is drawn as this box just below its plane
_GRIPPER_HALF = 0.012  # [m]
CONE_LENGTH = 0.05  # [m] drawn length of a stretching cone


def default_blueprint() -> rrb.Blueprint:
    """The layout sent with every recording: the 3D scene beside the metric plots."""
    plots = rrb.Tabs(
        rrb.TimeSeriesView(name="stretch", origin="/metrics",
                           contents=["/metrics/stretch_ratio", "/metrics/max_edge_strain"]),
        rrb.TimeSeriesView(name="errors", origin="/metrics",
                           contents=["/metrics/task_error", "/metrics/control_error", "/metrics/model_error"]),
        rrb.TimeSeriesView(name="obstacles", origin="/metrics",
                           contents=["/metrics/max_penetration", "/metrics/min_obstacle_distance/**",
                                     "/metrics/min_link_obstacle_distance/**"]),
        rrb.TimeSeriesView(name="controller", origin="/metrics",
                           contents=["/metrics/solve_time_s", "/metrics/model_evals", "/metrics/iterations",
                                     "/metrics/active_constraints", "/metrics/failures"]),
        rrb.TimeSeriesView(name="flags", origin="/metrics", contents=["/metrics/torn", "/metrics/unstable"]),
        rrb.TimeSeriesView(name="arm tracking", origin="/metrics", contents=["/metrics/tracking_error/**"]),
        rrb.TextDocumentView(name="config", origin="/config"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="scene", origin="/", contents=["/**", "- /metrics/**", "- /config"]),
            rrb.Vertical(
                rrb.TimeSeriesView(name="task error", origin="/metrics/task_error"),
                plots,
                row_shares=[1, 2],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="step"),
        collapse_panels=False,
    )


def _quat_xyzw(q_wxyz) -> list[float]:
    w, x, y, z = (float(v) for v in q_wxyz)
    return [x, y, z, w]


def _log_obstacle(rec, obstacle) -> None:
    """One static obstacle at ``scene/obstacles/<name>`` (MuJoCo size convention)."""
    path = f"scene/obstacles/{obstacle.name}"
    quat = rr.Quaternion(xyzw=_quat_xyzw(obstacle.quat))
    pos = np.asarray(obstacle.pos, dtype=float)
    colour = [150, 150, 160] if obstacle.kind in ("halfspace", "box") else [200, 120, 80]
    if obstacle.kind == "box":
        arch = rr.Boxes3D(half_sizes=[obstacle.size], centers=[pos], quaternions=[quat], colors=[colour],
                          fill_mode="solid")
    elif obstacle.kind == "halfspace":
        # The solid is below the plane through pos (normal: local z): a thin box just under it.
        centre = pos - obstacle.rotation()[:, 2] * _HALFSPACE_HALF[2]
        arch = rr.Boxes3D(half_sizes=[_HALFSPACE_HALF], centers=[centre], quaternions=[quat],
                          colors=[[120, 120, 120, 90]], fill_mode="solid")
    elif obstacle.kind == "cylinder":
        radius, half = obstacle.size
        arch = rr.Cylinders3D(lengths=[2 * half], radii=[radius], centers=[pos], quaternions=[quat],
                              colors=[colour], fill_mode="solid")
    elif obstacle.kind == "capsule":
        radius, half = obstacle.size
        # Rerun's capsule starts at its translation and extends along local +z.
        start = pos - obstacle.rotation()[:, 2] * half
        arch = rr.Capsules3D(lengths=[2 * half], radii=[radius], translations=[start], quaternions=[quat],
                             colors=[colour], fill_mode="solid")
    else:  # sphere
        arch = rr.Ellipsoids3D(radii=[obstacle.size[0]], centers=[pos], colors=[colour], fill_mode="solid")
    rec.log(path, arch, static=True)


def cone_strips(cones) -> list[np.ndarray]:
    """Rim circle and four generators of each stretching cone (origin, axis, cos half angle)."""
    strips = []
    t = np.linspace(0.0, 2 * np.pi, 17)
    for origin, axis, cos_half in cones:
        o, a = np.asarray(origin, float), np.asarray(axis, float)
        a = a / max(np.linalg.norm(a), 1e-12)
        half = float(np.arccos(np.clip(cos_half, -1.0, 1.0)))
        # Wide cones (>= ~85 deg) would be drawn huge: cap the drawn radius.
        radius = CONE_LENGTH * min(np.tan(half), 3.0) if half < np.pi / 2 else 3.0 * CONE_LENGTH
        u = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        v = np.cross(a, u)
        centre = o + CONE_LENGTH * a * (1.0 if half < np.pi / 2 else -1.0)
        rim = centre + radius * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * v)
        strips.append(rim)
        strips.extend(np.stack([o, rim[i]]) for i in (0, 4, 8, 12))
    return strips


def log_static(rec, scene, config: dict, gripper_names) -> None:
    """The static entities: view coordinates, ``config``, obstacles, targets, per-step entity styles."""
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("config", rr.TextDocument(json.dumps(config, indent=2, sort_keys=True),
                                      media_type=rr.MediaType.TEXT), static=True)
    for obstacle in scene.obstacles:
        _log_obstacle(rec, obstacle)
    if len(scene.targets):
        rec.log("scene/targets", rr.Points3D(scene.targets, radii=0.004, colors=[[40, 180, 60]]),
                static=True)
    radius = max(float(scene.object_radius), 0.003)
    rec.log("object/points", rr.Points3D.from_fields(radii=[radius], colors=[[60, 110, 220]]), static=True)
    rec.log("object/edges", rr.LineStrips3D.from_fields(radii=[radius / 3], colors=[[90, 140, 240]]),
            static=True)
    rec.log("desired/delta", rr.Arrows3D.from_fields(colors=[[40, 180, 60]]), static=True)
    rec.log("predicted/delta", rr.Arrows3D.from_fields(colors=[[230, 140, 30]]), static=True)
    rec.log("command", rr.Arrows3D.from_fields(colors=[[220, 40, 40]]), static=True)
    rec.log("constraints/cones", rr.LineStrips3D.from_fields(colors=[[200, 60, 200]]), static=True)
    rec.log("constraints/collision_normals", rr.Arrows3D.from_fields(colors=[[230, 200, 30]]), static=True)
    for name in gripper_names:
        rec.log(f"grippers/{name}", rr.Boxes3D(half_sizes=[[_GRIPPER_HALF] * 3], colors=[[220, 60, 60]],
                                               fill_mode="solid"), static=True)

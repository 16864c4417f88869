"""Arm mode of the task suite: a task's scene with arm+hand units in place of the floating grippers.

:func:`build_arm_physics` builds the same scene as :func:`dirigid_suite.mjcf_builder.build_mjcf`
(obstacles, flex object, materials, options), removes the floating grippers and their grasp
constraints, and attaches one iiwa-like arm with a three-finger hand per gripper of the spec
(:func:`dirigid_suite.arms.add_arms`). :class:`ArmGrippers` is the gripper driver of that scene: it
has the interface of :class:`dirigid_suite.grippers.FloatingGrippers` and drives the arms through
:class:`dirigid_suite.arms.ArmTracker`.

Frames. The task's gripper frame ``(x_g, R_g)`` is the floating gripper's (origin at the held point,
z axis from the held point toward the palm). The hand's ``grasp`` site has its z axis along the
approach direction, out of the palm, so the site frame is ``R_site = R_g R_OFF R_z(hand_yaw)``:
``R_OFF`` is half a turn about x (with ``hand_yaw`` 0 the fingers close along the gripper's y axis,
like the floating jaws), ``hand_yaw`` a per-arm turn about the approach axis that starts joint 7
near the middle of its range. The gripper
origin lies ``standoff`` beyond the grasp site along the approach: zero where the object hangs free;
where it lies on a support closer than the closed fingertips reach past the grasp site (5.4 mm), the
hand holds it from just above so that the fingertips clear the support by ``_FINGER_CLEARANCE``.
Commands move the origin target, ``x <- x + dx``, ``R <- exp([dth]x) R``; the site target follows
rigidly; the measured site gives ``gripper_pos`` / ``gripper_quat``.

Grasp. Each grasped vertex is tied by a ``connect`` equality between a site on its body and a site on
the palm at the vertex's rest position in the hand frame (site-to-site constraints need no reference
configuration), with the material's ``grasp_solref`` / ``grasp_solimp``. Hand geoms do not collide
with the object, so the closed fingers surround the rope end or cloth corner without squeezing it;
they collide with the task's obstacles through explicit pairs, the arm links with everything.

Base placement. :data:`LAYOUTS` holds one row per registered task: base poses chosen so that the
task's workspace (the scripted path of the pull-turn tasks, a box of grasp positions per gripper for
the control tasks) is reachable with the start orientation, joints clear of their limits and links
clear of obstacles (``tests/test_arm_tasks.py`` checks every row by IK). Other scenes get
:func:`default_layout`. A base that does not stand on an obstacle top gets a visual pedestal.
"""

from __future__ import annotations

import dataclasses
import functools
import xml.etree.ElementTree as ET
from typing import NamedTuple

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.mujoco import wrapper

from dirigid_suite.arms.ik import ArmTracker, TrackerConfig
from dirigid_suite.arms.model import (
    HAND_XML,
    NOMINAL_QPOS,
    ArmBase,
    ArmUnit,
    add_arms,
    robot_asset,
    set_arm_qpos,
    set_hand,
    unit_names,
)
from dirigid_suite.grippers import apply_rotation, quat_to_rot
from dirigid_suite.materials import material_for
from dirigid_suite.mjcf_builder import OBJECT_NAME, build_mjcf, vertex_rest_positions
from dirigid_suite.spec import SceneSpec

Vec3 = tuple[float, float, float]

#: Grasp-site frame in the gripper frame: half a turn about x (site z = approach = -gripper z).
R_OFF = np.diag([1.0, -1.0, -1.0])
HAND_CLOSURE = 1.0  # the hands hold fully closed: the most compact finger pose
_FINGER_CLEARANCE = 0.002  # [m] kept between the closed fingertips and a support under the object
_FAR = 1.0  # [m] link-obstacle distances are reported up to this value


def _yaw(deg: float) -> tuple[float, float, float, float]:
    """wxyz quaternion of a base turned ``deg`` degrees about z (its x axis then points that way)."""
    a = np.deg2rad(deg) / 2
    return (float(np.cos(a)), 0.0, 0.0, float(np.sin(a)))


@dataclasses.dataclass(frozen=True)
class ArmLayout:
    """Where the arms of one scene stand.

    Attributes:
        bases: per gripper, the pose of its arm's base (world frame; x axis: where the arm reaches).
        hand_yaw: per gripper, the hand's turn about its approach axis relative to the gripper frame
            [deg] (0: the fingers close along the gripper's y axis). Chosen so that joint 7 starts
            near the middle of its range.
        workspace: per gripper, ``(low, high)`` corners of the box of gripper origins the bases were
            chosen to reach with the start orientation; ``None`` for scripted scenes, whose path is
            the workspace.
        reachable_steps: for a scripted scene, how many steps of the script the arms can follow
            without the hand entering an obstacle (``None``: all of it).
    """

    bases: tuple[ArmBase, ...]
    hand_yaw: tuple[float, ...] | None = None
    workspace: tuple[tuple[Vec3, Vec3], ...] | None = None
    reachable_steps: int | None = None

    def hand_offsets(self) -> np.ndarray:
        """(G, 3, 3) grasp-site frame in each gripper frame: ``R_OFF R_z(hand_yaw)``."""
        yaws = np.deg2rad(self.hand_yaw if self.hand_yaw is not None else (0.0,) * len(self.bases))
        return np.stack([R_OFF @ quat_to_rot(np.array(_yaw(np.rad2deg(a)))) for a in yaws])


# One row per registered task. Bases stand at table-top height (rope tasks, pull-turn tasks) or
# 0.25 m below the object (cloth tasks on the floor), 0.4-0.6 m from the gripper's start, so that the
# grasp points stay 0.4-0.7 m from the base horizontally over the whole workspace: the hand-down
# reach of the arm without folding the elbow past its limit or stretching it straight. Where the
# table is too small for that, the base stands beside it on a pedestal.
LAYOUTS: dict[str, ArmLayout] = {
    # Grippers start at the rope ends (-0.23, 0, 1.0) and (0.35, 0, 1.0) and carry them around the
    # cylinder (axis (0, 0.1575), r 0.15) to its sides; bases on pedestals beyond the table's -x and
    # +x edges.
    "rope.wrapping_cylinder": ArmLayout(
        bases=(ArmBase((-0.8, 0.12, 0.7), _yaw(0.0)), ArmBase((0.82, 0.12, 0.7), _yaw(180.0))),
        hand_yaw=(180.0, 0.0),
        workspace=(((-0.4, -0.08, 0.9), (-0.15, 0.32, 1.1)), ((0.15, -0.08, 0.9), (0.42, 0.32, 1.1))),
    ),
    # The rope ends start at (0.7, 0.11, 0.8) and (0.7, 0.89, 0.8) and are laid on the Z path's tails
    # beside the boxes; bases on pedestals beyond the table's -y and +y edges.
    "rope.matching_zig_path": ArmLayout(
        bases=(ArmBase((0.6, -0.35, 0.7), _yaw(90.0)), ArmBase((0.8, 1.35, 0.7), _yaw(-90.0))),
        hand_yaw=(90.0, -90.0),
        # The path's tails run 1 cm from the boxes, inside the wrist's 6 cm radius: with the hand
        # pointing down the wrist stays 7 cm off the boxes' faces (a tilted hand gets closer).
        workspace=(((0.45, 0.05, 0.72), (0.75, 0.17, 0.86)), ((0.65, 0.83, 0.72), (0.95, 0.95, 0.86))),
    ),
    # One gripper pulls the rope end 0.86 m along +x, turns 3 rad about z and pulls back 1.02 m. Joint 7
    # turns with the hand; the base faces -y so that it runs +0.7 -> +2.2 (pull) -> -0.8 (turn) ->
    # -2.1 rad (pull back), inside its +-3.05 rad range. (The script turns at 5 rad/s, above joint 7's
    # published 3.1 rad/s: the arm follows the turn late, see tools/arm_tracking.py.)
    "rope.pull_turn": ArmLayout(bases=(ArmBase((0.74, 0.5, 0.7), _yaw(-90.0)),)),
    # Grippers start at the corners (0.075, -+0.235, 0.3) and carry the cloth past the pole onto the
    # low table (x -0.385..-0.175); bases on pedestals beside the path.
    "cloth.passing_single_pole": ArmLayout(
        bases=(ArmBase((-0.14, -0.72, 0.05), _yaw(90.0)), ArmBase((-0.14, 0.72, 0.05), _yaw(-90.0))),
        hand_yaw=(90.0, -90.0),
        workspace=(((-0.4, -0.35, 0.22), (0.12, -0.06, 0.45)), ((-0.4, 0.06, 0.22), (0.12, 0.35, 0.45))),
    ),
    # Grippers start at the corners (0.005, -+0.185, 0.51) and draw the cloth over the standing
    # cylinder and down the far side of the lying one (x -0.54, top z 0.61).
    "cloth.covering_two_cylinders": ArmLayout(
        bases=(ArmBase((-0.33, -0.7, 0.26), _yaw(90.0)), ArmBase((-0.33, 0.7, 0.26), _yaw(-90.0))),
        hand_yaw=(90.0, -90.0),
        workspace=(((-0.7, -0.26, 0.48), (0.02, -0.12, 0.72)), ((-0.7, 0.12, 0.48), (0.02, 0.26, 0.72))),
    ),
    # The grippers pull the edge 0.46 m along +x, turn half a turn about y and pull back 0.51 m; bases
    # beside the table on pedestals. A half turn about a horizontal axis through a point 2.5-66 mm
    # above the table swings any hand of this size under the table top: the arm follows the pull
    # and the first 22 steps (1.1 rad) of the turn, then its hand meets the table.
    "cloth.pull_turn": ArmLayout(
        bases=(ArmBase((0.34, -0.72, 0.7), _yaw(90.0)), ArmBase((0.34, 0.72, 0.7), _yaw(-90.0))),
        reachable_steps=252,
    ),
}


def default_layout(spec: SceneSpec) -> ArmLayout:
    """Bases for a scene without a row in :data:`LAYOUTS`: each 0.55 m from its gripper's start,
    horizontally away from the object's centre, 0.25 m below the gripper, facing it."""
    center = np.asarray(spec.object.center, dtype=float)
    bases, yaws = [], []
    for g, grip in enumerate(spec.grippers):
        p = np.asarray(grip.pos, dtype=float)
        away = (p - center)[:2]
        if np.linalg.norm(away) < 1e-6:
            away = np.array([0.0, -1.0 if g == 0 else 1.0])
        away = away / np.linalg.norm(away)
        xy = p[:2] + 0.55 * away
        heading = float(np.degrees(np.arctan2(-away[1], -away[0])))
        bases.append(ArmBase((float(xy[0]), float(xy[1]), float(p[2] - 0.25)), _yaw(heading)))
        # Joint 7 sits near the middle of its range when the hand's yaw offsets the arm's heading.
        yaws.append(float((180.0 - heading + 180.0) % 360.0 - 180.0))
    return ArmLayout(tuple(bases), hand_yaw=tuple(yaws))


def arm_layout(spec: SceneSpec) -> ArmLayout:
    """The layout of ``spec``: its row of :data:`LAYOUTS`, or :func:`default_layout`."""
    layout = LAYOUTS.get(spec.name) or default_layout(spec)
    if len(layout.bases) != len(spec.grippers):
        raise ValueError(f"{spec.name}: {len(layout.bases)} arm bases for {len(spec.grippers)} grippers")
    return layout


@functools.cache
def closed_hand_reach() -> float:
    """How far the closed hand's geoms reach past its grasp site along the approach axis [m]."""
    model = mujoco.MjModel.from_xml_path(str(robot_asset(*HAND_XML)))
    data = mujoco.MjData(model)
    for j in range(model.njnt):
        lo, hi = model.jnt_range[j]
        data.qpos[model.jnt_qposadr[j]] = lo + HAND_CLOSURE * (hi - lo)
    mujoco.mj_kinematics(model, data)
    site = model.site("grasp").id
    axis, origin = data.site_xmat[site].reshape(3, 3)[:, 2], data.site_xpos[site]
    reach = -np.inf
    for g in range(model.ngeom):
        # The fingers are capsules; the palm and mount lie far behind the grasp site.
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            r, h = model.geom_size[g, :2]
            z = data.geom_xmat[g].reshape(3, 3)[:, 2]
            for end in (-h, h):
                reach = max(reach, float(axis @ (data.geom_xpos[g] + end * z - origin)) + r)
    return reach


def standoffs(spec: SceneSpec) -> np.ndarray:
    """(G,) distance from the grasp site to the gripper origin along the approach [m]: how far the
    hand must hold the object from above for its closed fingertips to clear an obstacle ahead of
    them (a table under an object lying on it)."""
    from dirigid_suite.geometry import ObstacleSet

    out = np.zeros(len(spec.grippers))
    if not spec.obstacles:
        return out
    need = closed_hand_reach() + _FINGER_CLEARANCE
    obstacles = ObstacleSet(spec.obstacles, inflate=0.0)
    pos, rot = _start_frames(spec)
    approach = -rot[:, :, 2]  # the site's z axis: R_g R_OFF e_z
    lam = obstacles.segment_entry(pos, pos + need * approach)[0]
    return np.where(np.isfinite(lam), need * (1.0 - np.minimum(lam, 1.0)), 0.0)


def _start_frames(spec: SceneSpec) -> tuple[np.ndarray, np.ndarray]:
    pos = np.array([g.pos for g in spec.grippers], dtype=float)
    rot = quat_to_rot(np.array([g.quat for g in spec.grippers], dtype=float))
    return pos, rot


def _site_targets(pos: np.ndarray, rot: np.ndarray, standoff: np.ndarray, offset: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Grasp-site poses for gripper origins ``pos`` (G, 3), rotations ``rot`` (G, 3, 3)."""
    return pos + standoff[:, None] * rot[:, :, 2], rot @ offset


def _scene_without_grippers(spec: SceneSpec) -> mujoco.MjSpec:
    root = ET.fromstring(build_mjcf(spec))
    world = root.find("worldbody")
    for g in range(len(spec.grippers)):
        world.remove(world.find(f"./body[@name='gripper{g}']"))
    for equality in root.findall("equality"):  # the floating grasps only; flex edges are the flexcomp's
        root.remove(equality)
    return mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))


def _support_top(spec: SceneSpec, xy: np.ndarray) -> float:
    """Height of the highest obstacle top under ``xy`` (0 without one): where a pedestal starts."""
    from dirigid_suite.geometry import ObstacleSet

    if not spec.obstacles:
        return 0.0
    obstacles = ObstacleSet(spec.obstacles, inflate=0.0)
    zs = np.linspace(3.0, -1.0, 4001)  # top down, 1 mm apart
    dist = obstacles.signed_distance(np.column_stack([np.tile(xy, (zs.size, 1)), zs]))[0]
    hit = np.flatnonzero(dist <= 1e-9)
    return float(zs[hit[0]]) if hit.size else 0.0


def build_arm_spec(spec: SceneSpec) -> tuple[mujoco.MjSpec, tuple[ArmUnit, ...]]:
    """The uncompiled arm scene of ``spec`` and the names of its arm+hand units (unit g: gripper g)."""
    mat = material_for(spec.object.kind, spec.object.material)
    layout = arm_layout(spec)
    mspec = _scene_without_grippers(spec)
    obstacle_names = [f"obstacle/{o.name}" for o in spec.obstacles]
    for g, base in enumerate(layout.bases):
        bottom = _support_top(spec, np.asarray(base.pos[:2], float))
        height = base.pos[2] - bottom
        if height > 1e-3:  # a pedestal under a base that does not stand on an obstacle: visual only
            mspec.worldbody.add_geom(
                name=f"arm{g}_pedestal", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.1, height / 2, 0],
                pos=[base.pos[0], base.pos[1], bottom + height / 2], contype=0, conaffinity=0, group=1,
                rgba=[0.35, 0.35, 0.38, 1.0],
            )
    units = add_arms(mspec, layout.bases, prefixes=[f"arm{g}_" for g in range(len(layout.bases))],
                     obstacle_geoms=obstacle_names)
    for unit in units:
        # The hand's geoms are its collision and its visual geometry at once: show them by default.
        for body in unit.hand_bodies:
            for geom in mspec.body(body).geoms:
                geom.group = 2
    rest = vertex_rest_positions(spec.object)
    pos0, rot0 = _start_frames(spec)
    site_pos0, site_rot0 = _site_targets(pos0, rot0, standoffs(spec), layout.hand_offsets())
    for g, (grip, unit) in enumerate(zip(spec.grippers, units, strict=True)):
        palm = mspec.body(unit.palm_body)
        grasp = mspec.site(unit.grasp_site)
        local_rot = quat_to_rot(np.asarray(grasp.quat, dtype=float))
        for i in grip.grasped:
            in_site = site_rot0[g].T @ (rest[i] - site_pos0[g])
            palm.add_site(name=f"grasp{g}_{i}/hand", pos=list(np.asarray(grasp.pos) + local_rot @ in_site),
                          size=[0.002, 0, 0], group=4)
            mspec.body(f"{OBJECT_NAME}_{i}").add_site(name=f"grasp{g}_{i}/object", size=[0.002, 0, 0], group=4)
            mspec.add_equality(
                name=f"grasp{g}_{i}", type=mujoco.mjtEq.mjEQ_CONNECT, objtype=mujoco.mjtObj.mjOBJ_SITE,
                name1=f"grasp{g}_{i}/object", name2=f"grasp{g}_{i}/hand",
                solref=list(mat.grasp_solref), solimp=list(mat.grasp_solimp) + [0.5, 2.0],
            )
    return mspec, units


def build_arm_physics(spec: SceneSpec) -> dm_mujoco.Physics:
    """The compiled scene of ``spec`` with one arm+hand unit per gripper."""
    mspec, _ = build_arm_spec(spec)
    return dm_mujoco.Physics.from_model(wrapper.MjModel(mspec.compile()))


class LinkObstacles(NamedTuple):
    """Per arm and moving link (G arms, L links: link1 .. link7, then the hand), the nearest obstacle.

    ``command_jacobian[g, k]`` (3, 6) maps gripper ``g``'s command ``[dx, dth]`` to the displacement of
    the link's witness point under the tracker's (damped least-squares) inverse kinematics, so that a
    controller can write the collision row ``distance + normal . (command_jacobian @ dq_g) >= l_c``
    per link. For the hand it equals the rigid-body map ``dx + dth x (point - gripper_pos)``.
    """

    distance: np.ndarray  # (G, L) signed distance [m], capped at 1 m (negative: penetration)
    normal: np.ndarray  # (G, L, 3) unit normal from the obstacle toward the link (0 when none is near)
    point: np.ndarray  # (G, L, 3) the link's point nearest to that obstacle [m], world frame
    command_jacobian: np.ndarray  # (G, L, 3, 6) d(point) / d(command)


class ArmGrippers:
    """Arms with three-finger hands as the task's grippers (the interface of ``FloatingGrippers``).

    Each control step the command moves the gripper-origin targets; the grasp-site targets
    follow rigidly (module docstring), :class:`~dirigid_suite.arms.ArmTracker` turns them into joint
    references once per step, and the servo targets are interpolated linearly in joint space over the
    physics substeps (with the tracker's velocity lead), so the arms see a smooth ramp rather than one
    jump per control step. Poses are measured: :meth:`pose` reads the grasp sites.

    Args:
        model: the compiled scene of :func:`build_arm_physics` for ``spec``.
        spec: the scene description.
        tracker_config: overrides of the tracker settings (``dt`` and ``hold_lead`` are set here).
    """

    def __init__(self, model: mujoco.MjModel, spec: SceneSpec, tracker_config: TrackerConfig | None = None):
        g_count = len(spec.grippers)
        self.units = tuple(unit_names(f"arm{g}_") for g in range(g_count))
        self.layout = arm_layout(spec)
        self._model = model
        self._substeps = int(round(spec.control_dt / model.opt.timestep))
        # The servo targets are interpolated over the substeps (see substep()), so the tracker's own
        # correction for a target held over the whole step is off; the lead that remains is the
        # servo's velocity feed-forward, (kv + damping) / kp.
        config = dataclasses.replace(tracker_config or TrackerConfig(), dt=spec.control_dt, hold_lead=0.0)
        names = [f"obstacle/{o.name}" for o in spec.obstacles]
        self.obstacle_geoms = np.array([model.geom(n).id for n in names], dtype=int)
        self.tracker = ArmTracker(model, self.units, config, obstacle_geoms=self.obstacle_geoms)
        self._dt = spec.control_dt
        self._lead = self.tracker._lead  # (G, 7) the servos' velocity lead [s]
        self.body_ids = np.array([model.body(u.palm_body).id for u in self.units])
        self.hand_geoms = tuple(
            np.flatnonzero(np.isin(model.geom_bodyid, [model.body(b).id for b in u.hand_bodies])
                           & ((model.geom_contype | model.geom_conaffinity) != 0))
            for u in self.units
        )
        self.link_names = tuple(names[1:] for names in self.tracker.link_names)  # the base never moves
        self._site = np.array([model.site(u.grasp_site).id for u in self.units])
        self._act = np.stack([u.actuator_ids(model) for u in self.units])
        self._qadr = np.stack([u.qpos_adr(model) for u in self.units])
        self._joints = np.stack([u.joint_ids(model) for u in self.units])
        self._ctrl_lo = model.actuator_ctrlrange[self._act, 0]
        self._ctrl_hi = model.actuator_ctrlrange[self._act, 1]
        self.standoff = standoffs(spec)
        self.hand_offset = self.layout.hand_offsets()
        self._pos0, self._rot0 = _start_frames(spec)
        self.q0 = self._start_configuration()
        # The posture the IK's null space keeps: the start configuration, so that the arms do not
        # start a self-motion toward NOMINAL_QPOS when the episode begins.
        self.tracker.nominal = self.q0.copy()
        self.reset()

    # -- set-up ----------------------------------------------------------------------------------

    def _start_configuration(self) -> np.ndarray:
        """(G, 7) joint positions that put the grasp sites at the start poses (IK from NOMINAL_QPOS)."""
        scratch = mujoco.MjData(self._model)
        for unit in self.units:
            set_arm_qpos(self._model, scratch, unit, NOMINAL_QPOS)
        mujoco.mj_kinematics(self._model, scratch)
        self.tracker.reset(scratch)
        q, err = self.tracker.solve(scratch, *_site_targets(self._pos0, self._rot0, self.standoff,
                                                             self.hand_offset))
        if err > 1e-5:
            raise ValueError(f"the arms cannot reach the grippers' start poses (pose error {err:.3g})")
        return q

    def reset(self) -> None:
        """Back to the start poses (call after ``mj_resetData``; the next :meth:`hold` places the arms)."""
        self._pos, self._rot = self._pos0.copy(), self._rot0.copy()
        self._placed = False
        self._q_start = self.q0.copy()
        self._q_end = self.q0.copy()
        self._v_end = np.zeros_like(self.q0)
        self.last_result = None

    def _place(self, data: mujoco.MjData) -> None:
        m = self._model
        for unit, q in zip(self.units, self.q0, strict=True):
            set_arm_qpos(m, data, unit, q)
            set_hand(m, data, unit, HAND_CLOSURE)
        self.tracker.reset(data)
        self._placed = True

    # -- driving ---------------------------------------------------------------------------------

    def hold(self, data: mujoco.MjData) -> None:
        """Keep the arms at their current joint reference (placing them at the start pose first)."""
        if not self._placed:
            self._place(data)
        data.ctrl[self._act] = self.tracker.q_ref

    def begin_step(self, data: mujoco.MjData, dq: np.ndarray) -> None:
        """Move the targets by the (6G,) command and compute this step's joint references."""
        if not self._placed:
            self._place(data)
        dq = np.asarray(dq, float).reshape(-1, 6)
        self._pos = self._pos + dq[:, :3]
        self._rot = np.stack([quat_to_rot(apply_rotation(self._quat_of(r), w))
                              for r, w in zip(self._rot, dq[:, 3:], strict=True)])
        self._q_start = self.tracker.q_ref.copy()
        self.last_result = self.tracker.step(data, *self.targets())
        self._q_end = self.last_result.q_ref
        self._v_end = (self._q_end - self._q_start) / self._dt

    def substep(self, data: mujoco.MjData, k: int, n: int) -> None:
        """Servo targets for substep ``k`` of ``n``: the joint reference interpolated linearly from the
        start to the end of the step, taken at the middle of the substep, plus the velocity lead.

        The force of a substep sets the state at its end: a target taken at the substep's start lags
        about one substep of motion while moving, one taken at its end overshoots more when the
        command stops; the midpoint measured best over the tasks at 1 cm per step.
        """
        f = (k + 0.5) / n
        ctrl = self._q_start + f * (self._q_end - self._q_start) + self._lead * self._v_end
        data.ctrl[self._act] = np.clip(ctrl, self._ctrl_lo, self._ctrl_hi)

    def end_step(self, data: mujoco.MjData) -> None:
        """Nothing to snap: the arms are where the physics put them."""

    # -- measurements ----------------------------------------------------------------------------

    @staticmethod
    def _quat_of(rot: np.ndarray) -> np.ndarray:
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot).ravel())
        return q

    def targets(self) -> tuple[np.ndarray, np.ndarray]:
        """Commanded grasp-site positions (G, 3) and rotations (G, 3, 3) at the end of the step."""
        return _site_targets(self._pos, self._rot, self.standoff, self.hand_offset)

    def pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Measured gripper origins (G, 3) [m] and orientations (G, 4) wxyz, from the grasp sites."""
        site_pos = data.site_xpos[self._site]
        site_rot = data.site_xmat[self._site].reshape(-1, 3, 3)
        pos = site_pos + self.standoff[:, None] * site_rot[:, :, 2]
        quat = np.stack([self._quat_of(r @ o.T) for r, o in zip(site_rot, self.hand_offset, strict=True)])
        return pos.copy(), quat

    def joint_positions(self, data: mujoco.MjData) -> np.ndarray:
        """(G, 7) measured arm joint positions [rad]."""
        return data.qpos[self._qadr].copy()

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(G, 7) lower and upper joint limits [rad]."""
        r = self._model.jnt_range[self._joints]
        return r[..., 0].copy(), r[..., 1].copy()

    def tracking_error(self, data: mujoco.MjData) -> np.ndarray:
        """(G,) distance of each measured grasp site from its commanded target [m]."""
        return np.linalg.norm(data.site_xpos[self._site] - self.targets()[0], axis=1)

    def link_distances(self, data: mujoco.MjData) -> np.ndarray:
        """(G, L) per moving link (link1 .. link7, hand), the signed distance to the nearest obstacle [m]."""
        return self.link_obstacles(data, jacobian=False).distance

    def link_obstacles(self, data: mujoco.MjData, jacobian: bool = True) -> LinkObstacles:
        """Per arm and moving link: nearest obstacle, witness point, normal and command Jacobian.

        Uses the geom poses and joint axes as last computed in ``data`` (``mj_kinematics`` suffices).
        """
        near = self.tracker.link_distances(data, distmax=_FAR)
        dist = near.distance[:, 1:]
        point = near.link_point[:, 1:].copy()
        found = np.isfinite(dist)
        v = point - near.obstacle_point[:, 1:]
        norm = np.linalg.norm(v, axis=-1, keepdims=True)
        normal = np.where(found[..., None] & (norm > 1e-12), np.sign(np.where(dist == 0, 1.0, dist))[..., None]
                          * v / np.maximum(norm, 1e-12), 0.0)
        bodies = self.tracker._link_bodies[:, 1:]
        point = np.where(found[..., None], point, data.xpos[bodies])
        dist = np.where(found, dist, _FAR)
        jac = np.zeros(dist.shape + (3, 6))
        if jacobian:
            for g in range(len(self.units)):
                jac[g] = self._command_jacobian(data, g, point[g])
        return LinkObstacles(dist, normal, point, jac)

    def _command_jacobian(self, data: mujoco.MjData, g: int, points: np.ndarray) -> np.ndarray:
        """(L, 3, 6): displacement of ``points`` (on links 1..7, hand) per gripper command, under the
        tracker's damped least-squares map from site motion to joint motion."""
        anchor = data.xanchor[self._joints[g]]  # (7, 3) the arm's hinge joints
        axis = data.xaxis[self._joints[g]]
        site = data.site_xpos[self._site[g]]
        jac_site = np.vstack([np.cross(axis, site - anchor).T, axis.T])  # (6, 7)
        w = self.tracker._weights[:, None]
        jw = w * jac_site
        lam2 = self.tracker.config.damping ** 2
        pinv = jw.T @ np.linalg.solve(jw @ jw.T + lam2 * np.eye(6), np.diag(w[:, 0]))  # (7, 6)
        # Command of the gripper origin -> twist of the site: v_site = dx + dth x (site - origin).
        origin = site + self.standoff[g] * data.site_xmat[self._site[g]].reshape(3, 3)[:, 2]
        s = site - origin
        to_site = np.eye(6)
        to_site[:3, 3:] = -np.array([[0, -s[2], s[1]], [s[2], 0, -s[0]], [-s[1], s[0], 0]])
        qmap = pinv @ to_site  # (7, 6)
        out = np.zeros((len(points), 3, 6))
        for k, p in enumerate(points):
            # Link k (0-based: link1 ..) moves with joints 1..k+1; the hand (last) with all seven.
            n_joints = min(k + 1, 7)
            jp = np.cross(axis[:n_joints], p - anchor[:n_joints]).T  # (3, n)
            out[k] = jp @ qmap[:n_joints]
        return out


def workspace_targets(spec: SceneSpec, every: int = 10) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per gripper, gripper-origin poses the layout must reach: positions (N, 3), rotations (N, 3, 3).

    For a scripted scene, every ``every``-th pose along the reachable part of the script; otherwise the
    corners and centre of the layout's workspace box, with the start orientation (start pose first).
    """
    pos0, rot0 = _start_frames(spec)
    layout = arm_layout(spec)
    out = []
    for g in range(len(spec.grippers)):
        if spec.script:
            pos, rot = [pos0[g]], [rot0[g]]
            p, q = pos0[g].copy(), ArmGrippers._quat_of(rot0[g])
            dqs = np.concatenate([np.tile(np.asarray(seg.dq, float)[6 * g: 6 * g + 6], (seg.steps, 1))
                                  for seg in spec.script])
            for k, dq in enumerate(dqs[: layout.reachable_steps], start=1):
                p, q = p + dq[:3], apply_rotation(q, dq[3:])
                if k % every == 0:
                    pos.append(p.copy())
                    rot.append(quat_to_rot(q))
            out.append((np.array(pos), np.array(rot)))
        elif layout.workspace is not None:
            lo, hi = (np.asarray(c, float) for c in layout.workspace[g])
            corners = np.array([[(lo, hi)[b >> i & 1][i] for i in range(3)] for b in range(8)])
            pos = np.vstack([pos0[g], (lo + hi) / 2, corners])
            out.append((pos, np.repeat(rot0[g][None], len(pos), axis=0)))
        else:
            out.append((pos0[g][None], rot0[g][None]))
    return out

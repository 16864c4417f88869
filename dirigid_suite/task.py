"""The one task class of the suite: a deformable object held by grippers, in a scene from a spec.

Variants (gripper mode, time limit, step bound, noise) are constructor arguments, as in
``dm_control/suite/cartpole.py``; the scene itself is data (:class:`~dirigid_suite.spec.SceneSpec`).
The environment is ``dm_control.rl.control.Environment``: its ``step`` runs :meth:`DeformableTask.before_step`
(validation, the gripper command), ``physics.step`` (the substeps, driven by the gripper driver
through :class:`~dirigid_suite.physics.SubstepPhysics`) and :meth:`DeformableTask.after_step`.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import warnings

import mujoco
import numpy as np
from dm_control.suite import base
from dm_env import specs

from dirigid_suite import metrics
from dirigid_suite.desired_motion import DesiredMotionGoal
from dirigid_suite.grippers import FloatingGrippers
from dirigid_suite.materials import material_for
from dirigid_suite.mjcf_builder import OBJECT_NAME
from dirigid_suite.physics import SubstepPhysics, divergence_count
from dirigid_suite.scene import Scene
from dirigid_suite.spec import SceneSpec, vertex_rest_positions
from dirigid_suite.spec_checks import SceneWarning

GRIPPER_MODES = ("floating", "iiwa")
_FAR = 1.0  # [m] gripper-obstacle distances are reported up to this value


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """Options of a task (defaults of every registered task).

    Attributes:
        gripper: ``"floating"`` (free-floating grippers, the paper's setting) or ``"iiwa"`` (one
            arm with a three-finger hand per gripper).
        time_limit_steps: episode length in control steps; ``None`` keeps the scene's.
        d_max: per-gripper step bound; ``None`` keeps the scene's. Actions are clipped to it.
        terminate_on_tear: end the episode when the object tears (off: keep running past it).
        init_noise: std of the random offset of free vertices before settling [m].
    """

    gripper: str = "floating"
    time_limit_steps: int | None = None
    d_max: float | None = None
    terminate_on_tear: bool = True
    init_noise: float = 0.001

    def __post_init__(self) -> None:
        if self.gripper not in GRIPPER_MODES:
            raise ValueError(f"gripper must be one of {GRIPPER_MODES}, got {self.gripper!r}")
        if self.d_max is not None and not self.d_max > 0:
            raise ValueError(f"d_max must be positive, got {self.d_max}")
        if self.init_noise < 0:
            raise ValueError("init_noise must be >= 0")


class DeformableTask(base.Task):
    """Manipulate a rope or cloth toward a goal (or along a script) with 1-2 grippers.

    Observations (all copies, float64 unless stated): ``points`` (P, 3), ``velocities`` (P, 3),
    ``gripper_pos`` (G, 3), ``gripper_quat`` (G, 4) wxyz, ``desired_delta`` (P, 3) [m per step],
    ``desired_weight`` (P,), ``stretch_ratio`` () (gamma, the paper's Eq. 11 over all point pairs),
    ``max_edge_strain`` () (largest edge length / rest length now), ``torn`` () bool (the largest edge
    strain has stayed above the material's ``tear_strain`` for its ``tear_window`` control steps),
    ``task_error`` () [m], ``max_penetration`` () [m], ``gripper_obstacle_distance`` (G,) [m],
    ``gripper_obstacle_normal`` (G, 3) unit, from the nearest obstacle toward the gripper,
    ``gripper_obstacle_point`` (G, 3) the gripper's point nearest to that obstacle [m],
    ``unstable`` () bool (the simulation diverged and the episode was ended).

    Arm mode (``gripper="iiwa"``, :mod:`dirigid_suite.arms.physics`): the gripper pose is measured at
    each hand's grasp site, and ``gripper_obstacle_*`` are computed over the hand's geoms (palm and
    fingers). Added keys, per arm ``g`` and moving link ``k`` (L = 8: link1 .. link7, then the hand;
    names in ``task.grippers.link_names``): ``joint_positions`` (G, 7) [rad], ``tracking_error`` (G,)
    [m] (grasp site vs its commanded target), ``link_obstacle_distance`` (G, L) [m] (signed, capped at
    1 m), ``link_obstacle_normal`` (G, L, 3) unit, from the nearest obstacle toward the link (zero
    where none is within 1 m),
    ``link_obstacle_point`` (G, L, 3) the link's witness point, and ``link_command_jacobian``
    (G, L, 3, 6), the displacement of that point per gripper command ``[dx_g, dth_g]`` under the arm's
    inverse kinematics. A controller's per-link collision row is then
    ``distance + normal . (J @ dq_g) >= l_c``; the witness point relative to the gripper,
    ``link_obstacle_point - gripper_pos``, gives the rigid-body version ``dx + dth x r``, exact for the
    hand and a first approximation for the links.
    Action: (6G,) ``[dx_g, dth_g]`` per gripper, world frame [m, rad per control step], each
    gripper's command moved into the scene's step set (:class:`~dirigid_suite.step_bound.StepBound`:
    rotation capped at ``max_rotation``, then the 6-vector scaled to weighted norm
    ``sqrt(|dx|^2 + (w |dth|)^2) <= d_max``). The action spec's element bounds (``d_max`` on
    translation, ``max_rotation`` on rotation) are the box around that set.
    Reward: ``-task_error`` (0 for goal-less tasks).
    """

    def __init__(self, spec: SceneSpec, config: TaskConfig = TaskConfig(), random=None):
        super().__init__(random=random)
        self.spec = spec
        self.config = config
        self.material = material_for(spec.object.kind, spec.object.material)
        self.d_max = float(config.d_max if config.d_max is not None else spec.d_max)
        self.time_limit_steps = int(
            config.time_limit_steps if config.time_limit_steps is not None else spec.time_limit_steps
        )
        self.goal = DesiredMotionGoal(spec.goal, spec.bounds, spec.obstacles, self.material.radius)
        self.grippers = None  # bound to the compiled model in bind()
        self.scene: Scene | None = None
        self.unstable = False
        self._last: dict[str, np.ndarray] = {}
        # Largest edge strain of the last ``tear_window`` control steps (newest last): ``torn`` is
        # a sustained overstretch, not one step's spike.
        self._strain_history: collections.deque[float] = collections.deque(maxlen=self.material.tear_window)
        self._strain: np.ndarray | None = None  # (E,) edge strains after the last step (shared with the observation)
        self._steps = 0  # control steps of this episode
        self._left_bounds = False  # a gripper left the bounds this episode (warned once)
        self.start_offset = np.zeros(3)  # [m] this episode's random translation of the start poses

    # -- set-up ---------------------------------------------------------------------------------

    def bind(self, physics: SubstepPhysics) -> None:
        """Resolve names to ids, build the static :class:`Scene` and install the gripper driver as
        the physics' substep hook (once per compiled model, before the first episode)."""
        if not isinstance(physics, SubstepPhysics):
            raise TypeError(f"the task needs a SubstepPhysics (dirigid_suite.physics), got {type(physics).__name__}")
        m = physics.model.ptr
        g_count = len(self.spec.grippers)
        if self.config.gripper == "floating":
            self.grippers = FloatingGrippers(m, g_count, self.spec.control_dt)
        else:
            from dirigid_suite.arms.physics import ArmGrippers  # loaded on demand

            self.grippers = ArmGrippers(m, self.spec)
        physics.substep_hook = self.grippers.substep
        vert_bodies = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{OBJECT_NAME}_{i}")
                       for i in range(self.spec.object.num_points)]
        self._vertex_dofs = np.concatenate(
            [np.arange(m.body_dofadr[b], m.body_dofadr[b] + m.body_dofnum[b]) for b in vert_bodies]
        )
        self._vertex_qpos = np.concatenate(
            [m.jnt_qposadr[m.body_jntadr[b]] + np.arange(3) for b in vert_bodies]
        ).reshape(-1, 3)
        self._vertex_offset = m.body_pos[vert_bodies].copy()
        m.dof_damping[self._vertex_dofs] = self.material.damping
        self._vertex_mass = m.body_mass[m.dof_bodyid[self._vertex_dofs]].copy()
        names = [f"obstacle/{o.name}" for o in self.spec.obstacles]
        self._obstacle_geoms = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names])
        geom_names = []
        self._gripper_geoms = []
        for g in range(g_count):
            if self.config.gripper == "floating":
                ids = [i for i in range(m.ngeom) if m.geom_bodyid[i] == self.grippers.body_ids[g]]
            else:  # the hand: palm and fingers, so the collision rows see the real hand
                ids = [int(i) for i in self.grippers.hand_geoms[g]]
            self._gripper_geoms.append(np.array(ids, dtype=int))
            geom_names.append(tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i) for i in ids))
        flex_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_FLEX, OBJECT_NAME)
        adr, num = m.flex_edgeadr[flex_id], m.flex_edgenum[flex_id]
        edges = m.flex_edge[adr : adr + num].copy()
        rest = vertex_rest_positions(self.spec.object)
        self._edges = edges
        self._rest_edge = np.linalg.norm(rest[edges[:, 1]] - rest[edges[:, 0]], axis=1)
        targets = self.spec.goal.targets if self.spec.goal.targets is not None else np.zeros((0, 3))
        self.scene = Scene(
            spec=self.spec,
            kind=self.spec.object.kind,
            num_points=self.spec.object.num_points,
            num_grippers=g_count,
            rest_points=rest,
            rest_geodesic=metrics.rest_geodesic(rest, self.spec.object.kind),
            grasped=tuple(np.array(g.grasped, dtype=int) for g in self.spec.grippers),
            edges=edges,
            rest_edge_lengths=self._rest_edge,
            structural_edges=metrics.grid_neighbour_edges(self.spec.object.kind, self.spec.object.count),
            obstacles=self.spec.obstacles,
            object_radius=self.material.radius,
            gamma_s=self.spec.gamma_s,
            tear_strain=self.material.tear_strain,
            success_threshold=self.spec.goal.success_threshold,
            d_max=self.d_max,
            dt=self.spec.control_dt,
            script=self.spec.script,
            targets=np.array(targets, dtype=float),
            gripper_mode=self.config.gripper,
            gripper_geoms=tuple(geom_names),
            rotation_weight=self.spec.rotation_weight,
            max_rotation=self.spec.max_rotation,
        )

    @functools.cached_property
    def _stretch(self) -> metrics.StretchRatio:
        return metrics.StretchRatio(self.scene.rest_geodesic)

    @functools.cached_property
    def substeps(self) -> int:
        n = self.spec.control_dt / self.material.timestep
        if abs(n - round(n)) > 1e-9:
            raise ValueError("the control period must be a whole number of physics steps")
        return int(round(n))

    # -- episode --------------------------------------------------------------------------------

    def initialize_episode(self, physics) -> None:
        """Reset, move the grippers (and the object) by a random start offset, perturb the free
        vertices, and let the object settle with the grippers still."""
        m, d = physics.model.ptr, physics.data.ptr
        mujoco.mj_resetData(m, d)
        self.grippers.reset()
        self.unstable = False
        self._move_to_start(physics)
        self._strain_history.clear()  # the start motion is not part of the episode
        self._strain = None
        self._steps = 0
        self._left_bounds = False
        if self.config.init_noise > 0:
            noise = self.random.normal(0.0, self.config.init_noise, size=self._vertex_qpos.shape)
            d.qpos[self._vertex_qpos] += noise
        # Dynamic relaxation: whenever the kinetic energy passes a peak, stop every vertex. The
        # object falls into its static equilibrium in a few oscillations, without the creeping
        # that heavy damping of light vertices gives.
        n_settle = int(round(self.material.settle_time / self.material.timestep))
        warn0 = divergence_count(d)
        ke_prev = 0.0
        for _ in range(n_settle):
            self.grippers.hold(d)
            mujoco.mj_step(m, d)
            v = d.qvel[self._vertex_dofs]
            ke = float(np.dot(self._vertex_mass * v, v))  # vertices only: the grippers stand still
            if ke < ke_prev:
                d.qvel[:] = 0.0
                ke = 0.0
            ke_prev = ke
        if divergence_count(d) != warn0:
            raise RuntimeError(f"{self.spec.name}: the object did not settle (simulation diverged)")
        d.qvel[:] = 0.0
        self.grippers.hold(d)
        d.time = 0.0
        mujoco.mj_forward(m, d)
        self._last = {}

    def _move_to_start(self, physics) -> None:
        """Translate every gripper by one random offset (uniform within the scene's
        ``start_offset`` half-widths), in control steps of at most 2.5 mm through the gripper
        driver, so that it works the same with floating grippers and with arms. The object is
        carried along rigidly, unstretched; settling then starts from a seed-dependent pose."""
        half = np.asarray(self.spec.start_offset, float)
        self.start_offset = np.zeros(3)
        if not half.any():
            return
        offset = self.random.uniform(-half, half)
        self.start_offset = offset
        n = max(1, int(np.ceil(np.linalg.norm(offset) / 0.0025)))
        dq = np.zeros((self.scene.num_grippers, 6))
        dq[:, :3] = offset / n
        for _ in range(n):
            self.step_physics(physics, dq.ravel())
        if self.unstable:
            raise RuntimeError(f"{self.spec.name}: the simulation diverged while moving to the start pose")

    def validate_action(self, action) -> np.ndarray:
        """The action as a clipped (6G,) float array; ``ValueError`` (state untouched) if malformed."""
        size = self.scene.action_size
        try:
            a = np.asarray(action, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"action must be a float array of shape ({size},), got {action!r}") from exc
        if a.shape != (size,):
            raise ValueError(f"action must have shape ({size},) ([dx, dth] per gripper), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action of shape ({size},) must be finite, got {a}")
        return self.scene.step_bound.clip(a)

    def before_step(self, action, physics) -> None:
        """Validate ``action`` (``ValueError``, nothing changed, if malformed), clip it to the step
        set and start the grippers' motion; ``physics.step`` then runs the substeps."""
        self.grippers.begin_step(physics.data.ptr, self.validate_action(action))

    def after_step(self, physics) -> None:
        """End the control step: grippers at their commanded pose, strains and the tear window
        updated, divergence recorded (``unstable``)."""
        d = physics.data.ptr
        if physics.diverged:
            self.unstable = True
        self.grippers.end_step(d)
        self._strain = self._edge_strain(d)
        self._strain_history.append(float(self._strain.max()))
        self._steps += 1
        self._warn_if_out_of_bounds(d)
        # Not mj_forward (it costs as much as a physics step): kinematics alone brings the gripper
        # geoms up to date for distance queries; points are read from qpos.
        mujoco.mj_kinematics(physics.model.ptr, d)
        self._last = {}

    def step_physics(self, physics: SubstepPhysics, action: np.ndarray) -> None:
        """One whole control step of the already validated (6G,) ``action``: what the environment's
        ``step`` runs between validation and the observation (also the start motion of a reset)."""
        self.grippers.begin_step(physics.data.ptr, action)
        physics.step(self.substeps)
        self.after_step(physics)

    # -- observation ----------------------------------------------------------------------------

    def _gripper_obstacle(self, physics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per gripper: distance of its geometry to the nearest obstacle, the unit normal from that
        obstacle toward the gripper, and the gripper's witness point (nearest to the obstacle)."""
        m, d = physics.model.ptr, physics.data.ptr
        g_count = self.scene.num_grippers
        dist = np.full(g_count, _FAR)
        normal = np.zeros((g_count, 3))
        point = self.grippers.pose(d)[0]
        fromto = np.zeros(6)
        for g in range(g_count):
            for gg in self._gripper_geoms[g]:
                for og in self._obstacle_geoms:
                    dd = mujoco.mj_geomDistance(m, d, int(gg), int(og), _FAR, fromto)
                    if dd < dist[g]:
                        v = fromto[:3] - fromto[3:]
                        nv = np.linalg.norm(v)
                        dist[g] = dd
                        normal[g] = (np.sign(dd) if dd != 0 else 1.0) * v / nv if nv > 1e-12 else 0.0
                        point[g] = fromto[:3]
        return dist, normal, point

    def _warn_if_out_of_bounds(self, d) -> None:
        """Warn once per episode when a gripper leaves the desired-motion bounds (the field, and so
        the desired motion, ends there)."""
        if self._left_bounds:
            return
        pos = self.grippers.pose(d)[0]
        low, high = np.asarray(self.spec.bounds.low), np.asarray(self.spec.bounds.high)
        out = np.flatnonzero(np.any((pos < low) | (pos > high), axis=1))
        if out.size:
            self._left_bounds = True
            g = int(out[0])
            warnings.warn(f"{self.spec.name}: gripper {self.spec.grippers[g].name!r} left the bounds "
                          f"{low.tolist()}..{high.tolist()} at step {self._steps} (at {np.round(pos[g], 3).tolist()})",
                          SceneWarning, stacklevel=2)

    def _points(self, d) -> np.ndarray:
        # Vertex bodies hang from the world on three world-aligned slide joints: position = body
        # offset + joint displacement, exact and current right after mj_step.
        return self._vertex_offset + d.qpos[self._vertex_qpos]

    def _edge_strain(self, d) -> np.ndarray:
        return metrics.edge_strain(self._points(d), self._edges, self._rest_edge)

    def sustained_strain(self) -> float:
        """The smallest of the largest edge strains of the last ``tear_window`` control steps: the
        strain the object has held for that long (0 before that many steps)."""
        if len(self._strain_history) < self.material.tear_window:
            return 0.0
        return float(min(self._strain_history))

    def observation_values(self, physics) -> dict[str, np.ndarray]:
        """All observations of the current state (cached until the state changes)."""
        if self._last:
            return self._last
        d = physics.data.ptr
        points = self._points(d)
        vel = d.qvel[self._vertex_dofs].reshape(-1, 3)
        pos, quat = self.grippers.pose(d)
        desired = self.goal(points)
        # After a step its strains are already known (the tear rule needed them); after a reset not.
        strain = self._strain if self._strain is not None else metrics.edge_strain(points, self._edges,
                                                                                     self._rest_edge)
        arm_mode = self.config.gripper != "floating"
        if arm_mode:
            # The hand is the arms' last link: its row of the per-link query is the gripper's.
            links = self.grippers.link_obstacles(d)
            dist, normal, witness = links.distance[:, -1], links.normal[:, -1], links.point[:, -1]
        else:
            dist, normal, witness = self._gripper_obstacle(physics)
        penetration = self.scene.obstacle_set.penetration(points) if self.scene.obstacles else np.zeros(1)
        self._last = {
            "points": points,
            "velocities": vel,
            "gripper_pos": pos,
            "gripper_quat": quat,
            "desired_delta": desired.delta,
            "desired_weight": desired.weight,
            "stretch_ratio": np.float64(self._stretch(points)),
            "max_edge_strain": np.float64(strain.max()),
            "torn": np.bool_(self.sustained_strain() > self.scene.tear_strain),
            "task_error": np.float64(desired.task_error),
            "max_penetration": np.float64(penetration.max()),
            "gripper_obstacle_distance": dist,
            "gripper_obstacle_normal": normal,
            "gripper_obstacle_point": witness,
            "unstable": np.bool_(self.unstable),
        }
        if arm_mode:
            self._last.update(
                joint_positions=self.grippers.joint_positions(d),
                tracking_error=self.grippers.tracking_error(d),
                link_obstacle_distance=links.distance,
                link_obstacle_normal=links.normal,
                link_obstacle_point=links.point,
                link_command_jacobian=links.command_jacobian,
            )
        return self._last

    def get_observation(self, physics) -> dict[str, np.ndarray]:
        return {k: np.array(v, copy=True) for k, v in self.observation_values(physics).items()}

    def observation_spec(self, physics) -> dict[str, specs.Array]:
        p, g = self.scene.num_points, self.scene.num_grippers
        shapes = {
            "points": (p, 3), "velocities": (p, 3), "gripper_pos": (g, 3), "gripper_quat": (g, 4),
            "desired_delta": (p, 3), "desired_weight": (p,), "stretch_ratio": (), "max_edge_strain": (),
            "torn": (), "task_error": (), "max_penetration": (), "gripper_obstacle_distance": (g,),
            "gripper_obstacle_normal": (g, 3), "gripper_obstacle_point": (g, 3), "unstable": (),
        }
        if self.config.gripper != "floating":
            n_links = len(self.grippers.link_names[0])
            shapes.update(
                joint_positions=(g, 7), tracking_error=(g,), link_obstacle_distance=(g, n_links),
                link_obstacle_normal=(g, n_links, 3), link_obstacle_point=(g, n_links, 3),
                link_command_jacobian=(g, n_links, 3, 6),
            )
        flags = ("torn", "unstable")
        return {k: specs.Array(s, bool if k in flags else np.float64, name=k) for k, s in shapes.items()}

    def action_spec(self, physics) -> specs.BoundedArray:
        step = self.scene.step_bound
        bound = np.tile(np.r_[np.full(3, step.d_max), np.full(3, step.max_rotation)], self.scene.num_grippers)
        return specs.BoundedArray((self.scene.action_size,), np.float64, -bound, bound, name="gripper_delta")

    def get_reward(self, physics) -> float:
        return -float(self.observation_values(physics)["task_error"])

    def get_termination(self, physics) -> float | None:
        """0.0 (terminal, discount 0) when torn (if configured) or unstable; ``None`` otherwise."""
        obs = self.observation_values(physics)
        if self.unstable or (self.config.terminate_on_tear and bool(obs["torn"])):
            return 0.0
        return None

    def success(self, physics) -> bool:
        """Whether the task error is below the scene's success threshold (goal tasks only)."""
        if self.spec.goal.kind == "none":
            return False
        return float(self.observation_values(physics)["task_error"]) <= self.scene.success_threshold

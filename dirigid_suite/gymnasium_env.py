"""Every task as a Gymnasium environment: a thin wrapper around the dm-control environment.

>>> import gymnasium, dirigid_suite
>>> ids = dirigid_suite.register_environments()  # once per process (idempotent)
>>> env = gymnasium.make("dirigid/rope-wrapping_cylinder-v0", render_mode="rgb_array")
>>> obs, info = env.reset(seed=0)

or, for an environment of :func:`dirigid_suite.load` / :func:`dirigid_suite.load_scene`,
``to_gymnasium(env)``. ``gymnasium`` is an optional dependency (``pip install -e ".[gymnasium]"``);
this module imports without it, and :func:`to_gymnasium` / :func:`register_environments` then raise a
one-line ``ImportError`` saying so.

Spaces and episode ends:

- action: ``Box`` (6G,) float64 (the dtype of the dm-control action spec), the bounding box of the
  per-gripper step set (:class:`~dirigid_suite.step_bound.StepBound`): ``|dx_i| <= d_max`` [m] and
  ``|dth_i| <= min(max_rotation, d_max / rotation_weight)`` [rad] per control step. The step set itself
  is not a box (``sqrt(|dx|^2 + (w |dth|)^2) <= d_max`` and ``|dth| <= max_rotation``): an action
  in the box but outside the set is executed as its clip (``env.task.validate_action``: rotation capped
  at ``max_rotation``, then the gripper's 6-vector scaled to the weighted norm ``d_max``), so the box
  contains every executable action and every action of the box is accepted.
- observation: ``Dict`` of the task's observations, one ``Box`` per key of ``observation_spec()``
  with its shape and dtype: floats unbounded (``-inf..inf``: strains, distances, velocities have no
  honest finite bound), the flags ``torn`` and ``unstable`` ``Box(0, 1, (), bool)``.
- ``terminated``: the task ended the episode (torn with ``terminate_on_tear``, or the simulation
  diverged: dm_env ``LAST`` with discount 0) or the goal is reached (``task.success``; off with
  ``terminate_on_success=False``). ``truncated``: the time limit (``LAST`` with discount 1). Both
  are true when the goal is reached on the last step.
- ``reset(seed=s)`` reseeds the task's ``numpy.random.RandomState`` in place (``RandomState.seed``),
  so the episode is the one of ``load(..., task_kwargs={"random": s})``; without a seed the stream
  goes on. ``render()`` (``render_mode="rgb_array"``) is ``physics.render`` (H, W, 3) uint8, headless
  through the backend the package chose (:mod:`dirigid_suite.headless`).

Registration. gymnasium 1.x loads no plugins: the ``gymnasium.envs`` entry-point group of gymnasium
0.26-0.29 (``load_plugin_envs``) is gone, ``gymnasium/envs/__init__.py`` only registers its own
environments, and a package registers its ids when its code runs (``gymnasium.register_envs(module)``
is a no-op that only keeps the import). Registering at ``import dirigid_suite`` would be an
import-time side effect that loads gymnasium, dm_control and MuJoCo for every user (the task list
lives in the domain modules, which build on dm_control), ``import controllers`` included. So the ids
``dirigid/{domain}-{task}-v0`` (:func:`env_id`) are registered by an explicit, idempotent
:func:`register_environments`, with the string entry point :data:`ENTRY_POINT` (:func:`make_env`,
picklable: ``env.spec.make()`` and vector environments rebuild it) and ``kwargs={"domain", "task"}``.
``gymnasium.make(id, **kwargs)`` passes task options through (``gripper="iiwa"``,
``time_limit_steps=...``, ``render_kwargs=...``). No ``max_episode_steps``: the task truncates itself
at ``time_limit_steps``.

Why not shimmy's ``DmControlCompatibilityV0`` (shimmy 2.0.1, measured): it converts these specs and
passes ``check_env``, but it does not import without ``gymnasium[mujoco]`` (imageio, for its human
viewer), and ``import shimmy`` registers 86 foreign dm_control ids. Its action ``Box`` is the dm
action spec's, loose on rotation when ``d_max < rotation_weight * max_rotation``; it never terminates
on success, its ``info`` has no task flags, and it sets ``render_fps`` to ``1000 * dt`` (10 for
100 Hz) on the class-level ``metadata``. What would be left after overriding those is this module.
"""

from __future__ import annotations

import dm_env
import numpy as np
from dm_control.rl import control

from dirigid_suite.registry import ALL_TASKS, load

try:  # the optional extra: the module imports without it, and its functions say how to install it
    import gymnasium
    from gymnasium import spaces
except ImportError:
    gymnasium = None

INSTALL_HINT = 'the Gymnasium interface needs the optional dependency gymnasium: pip install -e ".[gymnasium]"'
NAMESPACE = "dirigid"
VERSION = 0
#: What ``gymnasium.make`` calls, with the registered ``kwargs`` and the caller's.
ENTRY_POINT = "dirigid_suite.gymnasium_env:make_env"
#: ``physics.render`` options of ``render()``: frame size [px] and camera (-1: the free camera).
DEFAULT_RENDER = {"height": 240, "width": 320, "camera_id": -1}
RENDER_MODES = ("rgb_array",)


def require_gymnasium() -> None:
    """``ImportError`` (one line, with the install command) when gymnasium is not installed."""
    if gymnasium is None:
        raise ImportError(INSTALL_HINT)


def env_id(domain: str, task: str) -> str:
    """The Gymnasium id of a registered task: ``"dirigid/{domain}-{task}-v0"``."""
    return f"{NAMESPACE}/{domain}-{task}-v{VERSION}"


def action_bound(step_bound, num_grippers: int) -> np.ndarray:
    """(6G,) half-widths of the bounding box of the step set: ``d_max`` [m] on each translation
    component, ``min(max_rotation, d_max / rotation_weight)`` [rad] on each rotation component (the
    largest rotation component of a pure rotation inside both the weighted ball and the rotation cap)."""
    rotation = min(step_bound.max_rotation, step_bound.d_max / step_bound.rotation_weight)
    return np.tile(np.r_[np.full(3, step_bound.d_max), np.full(3, rotation)], num_grippers)


def action_space(task) -> spaces.Box:
    """The ``Box`` (6G,) float64 around the task's per-gripper step set (see :func:`action_bound`)."""
    bound = action_bound(task.scene.step_bound, task.scene.num_grippers)
    return spaces.Box(-bound, bound, dtype=np.float64)


def observation_space(observation_spec: dict[str, dm_env.specs.Array]) -> spaces.Dict:
    """A ``Dict`` of one ``Box`` per observation: its shape and dtype, floats unbounded, bools 0..1."""
    boxes = {}
    for key, spec in observation_spec.items():
        if spec.dtype == np.bool_:
            boxes[key] = spaces.Box(0, 1, spec.shape, dtype=np.bool_)
        else:
            boxes[key] = spaces.Box(-np.inf, np.inf, spec.shape, dtype=spec.dtype)
    return spaces.Dict(boxes)


def task_info(env: control.Environment) -> dict:
    """The episode flags of the current state: ``torn``, ``unstable``, ``success`` (bool),
    ``task_error`` [m] and ``stretch_ratio`` (gamma, dimensionless) as Python scalars."""
    obs = env.task.observation_values(env.physics)
    return {
        "torn": bool(obs["torn"]),
        "unstable": bool(obs["unstable"]),
        "success": bool(env.task.success(env.physics)),
        "task_error": float(obs["task_error"]),
        "stretch_ratio": float(obs["stretch_ratio"]),
    }


def episode_end(timestep: dm_env.TimeStep, success: bool, terminate_on_success: bool) -> tuple[bool, bool]:
    """``(terminated, truncated)`` of a dm_env step: the task ended it (``LAST``, discount 0) or the
    goal is reached; the time limit (``LAST``, discount 1)."""
    ended = timestep.last()
    terminated = (ended and timestep.discount == 0) or (terminate_on_success and success)
    truncated = ended and timestep.discount > 0
    return bool(terminated), bool(truncated)


_Env = gymnasium.Env if gymnasium is not None else object  # without gymnasium the class is never built


class DirigidEnv(_Env):
    """A Gymnasium environment of one dm-control environment of the suite (see the module docstring).

    Args:
        env: an environment of :func:`dirigid_suite.load` or :func:`dirigid_suite.load_scene` (with the
            dict observation: ``flat_observation`` is refused at reset).
        render_mode: ``None`` or ``"rgb_array"``.
        render_kwargs: ``height``, ``width`` [px], ``camera_id`` of ``physics.render``
            (:data:`DEFAULT_RENDER` for the rest).
        terminate_on_success: end the episode (``terminated``) when the goal is reached.

    Attributes:
        dm_env: the wrapped ``dm_control.rl.control.Environment`` (``dm_env.task``, ``dm_env.physics``).
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 100}

    def __init__(self, env: control.Environment, render_mode: str | None = None, render_kwargs: dict | None = None,
                 terminate_on_success: bool = True):
        require_gymnasium()
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be None or one of {list(RENDER_MODES)}, got {render_mode!r}")
        unknown = sorted(set(render_kwargs or {}) - set(DEFAULT_RENDER))
        if unknown:
            raise ValueError(f"unknown render option(s) {unknown}; valid: {list(DEFAULT_RENDER)}")
        self.dm_env = env
        self.render_mode = render_mode
        self.render_kwargs = {**DEFAULT_RENDER, **(render_kwargs or {})}
        self.terminate_on_success = bool(terminate_on_success)
        self.action_space = action_space(env.task)
        self.observation_space = observation_space(env.observation_spec())
        # An instance copy: the frame rate is the scene's control rate, not a class-wide constant.
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / env.control_timestep()}
        self._needs_reset = True

    @property
    def task(self):
        """The :class:`~dirigid_suite.task.DeformableTask` (``task.scene`` for controllers)."""
        return self.dm_env.task

    @property
    def physics(self):
        return self.dm_env.physics

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """A new episode: ``(observation, info)``. ``seed`` (0 .. 2**32 - 1) reseeds the task's
        RandomState (the episode of ``random=seed``); no options are defined."""
        super().reset(seed=seed)
        if options:
            raise ValueError(f"reset takes no options, got {sorted(options)}")
        if seed is not None:
            self.task.random.seed(seed)  # in place: base.Task.random has no setter; same stream as RandomState(seed)
        timestep = self.dm_env.reset()
        self._check_dict_observation(timestep.observation)
        self._needs_reset = False
        return timestep.observation, task_info(self.dm_env)

    def step(self, action) -> tuple[dict, float, bool, bool, dict]:
        """One control step of the (6G,) ``[dx_g, dth_g]`` action, clipped to the step set:
        ``(observation, reward, terminated, truncated, info)``; reward is ``-task_error`` [m]."""
        if self._needs_reset:
            # dm_env would silently start a new episode here (and return no reward).
            raise RuntimeError("the episode has ended (or not started): call reset() first")
        timestep = self.dm_env.step(action)
        info = task_info(self.dm_env)
        terminated, truncated = episode_end(timestep, info["success"], self.terminate_on_success)
        self._needs_reset = terminated or truncated
        info["discount"] = float(timestep.discount)
        return timestep.observation, float(timestep.reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """(H, W, 3) uint8 frame of the current state (``render_mode="rgb_array"``), else ``None``."""
        if self.render_mode is None:
            return None
        try:
            return self.physics.render(**self.render_kwargs)
        except RuntimeError as exc:  # no OpenGL context (MUJOCO_GL=disable, or no EGL/OSMesa library)
            raise RuntimeError(f"cannot render: {exc} Install EGL or OSMesa (libegl1 / libosmesa6) "
                               "and set MUJOCO_GL=egl or osmesa, or use render_mode=None") from exc

    def close(self) -> None:
        """Nothing to release beyond what the dm-control environment holds (safe to call twice): the
        physics may belong to the caller of :func:`to_gymnasium`, so it is not freed here."""
        self.dm_env.close()
        self._needs_reset = True

    def _check_dict_observation(self, observation) -> None:
        if set(observation) != set(self.observation_space.spaces):
            raise ValueError("the wrapped environment has flat_observation=True; the Gymnasium interface "
                             "needs the dict observation its observation_spec() describes")


def to_gymnasium(env: control.Environment, render_mode: str | None = None, render_kwargs: dict | None = None,
                 terminate_on_success: bool = True) -> DirigidEnv:
    """The Gymnasium environment of an environment of :func:`dirigid_suite.load` or
    :func:`dirigid_suite.load_scene` (arguments: :class:`DirigidEnv`)."""
    require_gymnasium()
    return DirigidEnv(env, render_mode=render_mode, render_kwargs=render_kwargs,
                      terminate_on_success=terminate_on_success)


def make_env(domain: str, task: str, render_mode: str | None = None, render_kwargs: dict | None = None,
             terminate_on_success: bool = True, environment_kwargs: dict | None = None,
             **task_kwargs) -> DirigidEnv:
    """The registered entry point: ``load(domain, task, task_kwargs, environment_kwargs)`` wrapped.

    ``task_kwargs`` are :func:`dirigid_suite.load`'s (``gripper``, ``time_limit_steps``, ``d_max``, ...;
    ``random`` too, though ``reset(seed=...)`` is the Gymnasium way to seed)."""
    require_gymnasium()
    env = load(domain, task, task_kwargs=task_kwargs, environment_kwargs=environment_kwargs)
    return DirigidEnv(env, render_mode=render_mode, render_kwargs=render_kwargs,
                      terminate_on_success=terminate_on_success)


def register_environments() -> tuple[str, ...]:
    """Register ``dirigid/{domain}-{task}-v0`` for every task of :data:`dirigid_suite.ALL_TASKS` with
    Gymnasium (ids already registered are left alone: calling it again changes nothing); returns the ids."""
    require_gymnasium()
    ids = []
    for domain, task in ALL_TASKS:
        name = env_id(domain, task)
        if name not in gymnasium.registry:
            gymnasium.register(id=name, entry_point=ENTRY_POINT, kwargs={"domain": domain, "task": task})
        ids.append(name)
    return tuple(ids)

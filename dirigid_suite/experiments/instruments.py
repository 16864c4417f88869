"""What the experiments attach to :func:`~dirigid_suite.rollout.run_episode`, the one episode loop.

- :class:`Watched` wraps a controller and records, call by call, what the loop does not: the phase
  label, the stretch ratio the controller saw, its status, whether a stretching cone was binding;
  ``on_reset`` runs right after the episode's reset.
- :class:`StepClock` is an observer timing every step (wall and CPU time).
- :class:`Constant` is a controller sending the same command every step (a drive for timings and
  the hold experiment).

Step convention: the ``k``-th call of a controller or an observer is step ``k`` (0-based), which
starts from the state after ``k`` control steps.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

import controllers


class Watched:
    """``inner``, recording per call: ``phases`` (its ``phase`` before the call, ``""`` if it has
    none), ``gamma_seen`` (the observed stretch ratio), ``statuses`` and ``cone_binding`` (whether a
    stretching cone was among its active constraints). ``on_reset()`` runs after its reset, which
    ``run_episode`` calls right after the environment's: the start frame is taken there, and a
    :class:`StepClock` started."""

    def __init__(self, inner, on_reset=None):
        self.inner, self.on_reset = inner, on_reset
        self.phases: list[str] = []
        self.gamma_seen: list[float] = []
        self.statuses: list[str] = []
        self.cone_binding: list[bool] = []
        self.gamma_s = None  # the scene's, from reset()

    @property
    def name(self) -> str:
        return getattr(self.inner, "name", type(self.inner).__name__)

    @property
    def last_info(self):
        return self.inner.last_info

    def reset(self, scene) -> None:
        self.inner.reset(scene)
        self.gamma_s = scene.gamma_s
        self.phases, self.gamma_seen, self.statuses, self.cone_binding = [], [], [], []
        if self.on_reset is not None:
            self.on_reset()

    def __call__(self, observation: dict) -> np.ndarray:
        # The phase is read before the call: a scripted controller moves on to the next step's label.
        self.phases.append(str(getattr(self.inner, "phase", "")))
        self.gamma_seen.append(float(observation["stretch_ratio"]))
        action = self.inner(observation)
        info = self.inner.last_info
        self.cone_binding.append(any(n.startswith("cone") for n in info.active_constraints))
        self.statuses.append(info.status)
        return action


class StepClock:
    """Observer of ``run_episode`` timing each step: pass :meth:`start` as :class:`Watched`'s
    ``on_reset`` (the clock then starts between the reset and the first step) and the clock first
    among the observers. A step's time is the controller's call, the simulation with its
    observations and the loop's per-step metrics (under 0.1 ms)."""

    def __init__(self):
        self.started: float | None = None  # perf_counter [s] at the end of the reset
        self.cpu_started: float | None = None  # process_time [s] at the same moment
        self.stamps: list[float] = []  # perf_counter [s] at the end of each step
        self.cpu_stamps: list[float] = []

    def start(self) -> None:
        self.started, self.cpu_started = time.perf_counter(), time.process_time()

    def __call__(self, before, action, after, info) -> None:
        self.stamps.append(time.perf_counter())
        self.cpu_stamps.append(time.process_time())

    @property
    def wall(self) -> np.ndarray:
        """``(T,)`` wall time of each step [s]."""
        return np.diff([self.started, *self.stamps])

    @property
    def cpu(self) -> np.ndarray:
        """``(T,)`` CPU time of this process in each step [s] (on a shared machine: what the step
        costs when it has a core to itself)."""
        return np.diff([self.cpu_started, *self.cpu_stamps])


class Constant(controllers.Controller):
    """Every gripper sends ``per_gripper`` ((6,) ``[dx, dth]`` [m, rad]) every control step."""

    @dataclasses.dataclass(frozen=True)
    class Config:
        per_gripper: tuple[float, ...] = (0.0,) * 6

    name = "constant"

    def act(self, observation: dict) -> np.ndarray:
        return np.tile(np.asarray(self.config.per_gripper, float), self.scene.num_grippers)

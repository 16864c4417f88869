"""Per-step accuracy of deformation models against the simulation (``model_error``).

At every control step, from the state *before* the step, each model predicts every point's
displacement for the command the task actually executes (the controller's action clipped to
``d_max``); the simulation then executes it, and the error of the step is the RMS over points of
``|predicted - simulated|`` [m]. This is the measurement behind the paper's Fig. 4 and 5
(:mod:`dirigid_suite.experiments.model_accuracy` runs it on the pull-turn tasks).

>>> from dirigid_suite.experiments.model_error import model_errors, paper_models    # doctest: +SKIP
>>> env = dirigid_suite.load("rope", "pull_turn", task_kwargs={"random": 0})
>>> trace = model_errors(env, controllers.make("scripted"), paper_models(env.task.scene))
>>> trace.phase_means()["pull"]["directional"]       # mean RMS error while pulling [m]
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from dirigid_suite.experiments.instruments import Watched
from dirigid_suite.grippers import quat_to_rot
from dirigid_suite.rollout import Observer, run_episode


@dataclasses.dataclass(frozen=True)
class ModelEntry:
    """A model under test.

    Attributes:
        name: key of its series in the results (``"directional"``, ``"diminishing"``, ...).
        model: anything with ``predict(points, rest_geodesic, grasped, gripper_pos, gripper_rot, dq,
            obstacles=None) -> (P, 3)`` (``controllers.models``).
        obstacles: passed as ``obstacles`` to ``predict`` (an ``ObstacleSet`` or None).
    """

    name: str
    model: object
    obstacles: object = None


def paper_models(scene) -> tuple[ModelEntry, ...]:
    """The paper's comparison on ``scene``: directional rigidity with obstacle projection (Eq. 9,
    default gains) and diminishing rigidity with the authors' gains for the object kind."""
    from controllers.models import DiminishingRigidity, DirectionalRigidity  # controllers import us

    return (
        ModelEntry("directional", DirectionalRigidity(), scene.obstacle_set if scene.obstacles else None),
        ModelEntry("diminishing", DiminishingRigidity.for_object(scene.kind)),
    )


def rms(vectors: np.ndarray) -> float:
    """RMS over points of ``|v_i|`` for ``vectors`` ``(P, 3)`` [m] -> scalar [m]."""
    v = np.asarray(vectors, dtype=float)
    return float(np.sqrt(np.mean(np.einsum("ij,ij->i", v, v))))


def predict_all(entries: Sequence[ModelEntry], scene, observation: Mapping, dq: np.ndarray) -> dict:
    """Each model's predicted displacement ``(P, 3)`` [m] for command ``dq`` ``(6G,)`` at ``observation``."""
    rot = quat_to_rot(observation["gripper_quat"])
    return {
        e.name: np.asarray(
            e.model.predict(observation["points"], scene.rest_geodesic, scene.grasped,
                            observation["gripper_pos"], rot, dq, obstacles=e.obstacles),
            dtype=float,
        )
        for e in entries
    }


@dataclasses.dataclass(frozen=True)
class ModelErrorTrace:
    """Per-step model errors of one episode (``T`` steps).

    Attributes:
        task: the scene name, e.g. ``"rope.pull_turn"``.
        kind: ``"rope"`` or ``"cloth"``.
        dt: control period [s]; step ``k`` ends at time ``(k + 1) * dt``.
        errors: per model name, ``(T,)`` RMS over points of ``|predicted - simulated|`` [m].
        simulated_rms: ``(T,)`` RMS over points of the simulated displacement [m] (the error of a
            model that predicts no motion).
        phases: ``T`` labels of the controller's phase for each step (``""`` if it has none).
        commands: ``(T, 6G)`` executed (clipped) commands [m, rad].
        requested: ``(T, 6G)`` the controller's commands before clipping.
        stretch_ratio: ``(T,)`` gamma after each step.
        max_penetration: ``(T,)`` [m] deepest object point inside an obstacle after each step.
    """

    task: str
    kind: str
    dt: float
    errors: dict[str, np.ndarray]
    simulated_rms: np.ndarray
    phases: tuple[str, ...]
    commands: np.ndarray
    requested: np.ndarray
    stretch_ratio: np.ndarray
    max_penetration: np.ndarray

    @property
    def steps(self) -> int:
        return len(self.phases)

    @property
    def times(self) -> np.ndarray:
        """``(T,)`` [s] end time of each step."""
        return (np.arange(self.steps) + 1) * self.dt

    def phase_segments(self) -> list[tuple[str, int, int]]:
        """Maximal runs of equal phase labels as ``(label, start, stop)`` step indices (stop exclusive)."""
        out = []
        for k, label in enumerate(self.phases):
            if out and out[-1][0] == label:
                out[-1] = (label, out[-1][1], k + 1)
            else:
                out.append((label, k, k + 1))
        return out

    def phase_means(self) -> dict[str, dict[str, float]]:
        """Per phase label (in order of appearance), each model's mean error [m], the mean simulated
        RMS motion [m] and the step count."""
        out: dict[str, dict[str, float]] = {}
        labels = np.array(self.phases, dtype=object)
        for label in dict.fromkeys(self.phases):
            mask = labels == label
            row = {name: float(np.mean(err[mask])) for name, err in self.errors.items()}
            row["simulated_rms"] = float(np.mean(self.simulated_rms[mask]))
            row["steps"] = int(mask.sum())
            out[label] = row
        return out


class ModelErrors:
    """Observer of :func:`~dirigid_suite.rollout.run_episode` scoring ``models`` at every step.

    From the state before the step, each model predicts every point's displacement for the command
    the task executed (``env.task.validate_action(action)``: clipped to ``d_max``); the step's error
    is the RMS over points of ``|predicted - simulated|`` [m].
    """

    def __init__(self, env, models: Sequence[ModelEntry]):
        self.task, self.models = env.task, tuple(models)
        self.errors: dict[str, list[float]] = {e.name: [] for e in self.models}
        self.commands, self.requested = [], []  # (6G,) each: executed and as the controller sent it
        self.simulated_rms, self.stretch_ratio, self.max_penetration = [], [], []

    def __call__(self, before: dict, action: np.ndarray, after: dict, info) -> None:
        requested = np.asarray(action, dtype=float)
        executed = self.task.validate_action(requested)
        simulated = after["points"] - before["points"]
        for name, dp in predict_all(self.models, self.task.scene, before, executed).items():
            self.errors[name].append(rms(dp - simulated))
        self.commands.append(executed)
        self.requested.append(requested)
        self.simulated_rms.append(rms(simulated))
        self.stretch_ratio.append(float(after["stretch_ratio"]))
        self.max_penetration.append(float(after["max_penetration"]))

    def trace(self, phases: Sequence[str]) -> ModelErrorTrace:
        """The steps observed so far, labelled with ``phases`` (one label per step)."""
        scene = self.task.scene
        width = scene.action_size
        return ModelErrorTrace(
            task=self.task.spec.name,
            kind=scene.kind,
            dt=float(scene.dt),
            errors={name: np.asarray(v, dtype=float) for name, v in self.errors.items()},
            simulated_rms=np.asarray(self.simulated_rms, dtype=float),
            phases=tuple(phases),
            commands=np.asarray(self.commands, dtype=float).reshape(-1, width),
            requested=np.asarray(self.requested, dtype=float).reshape(-1, width),
            stretch_ratio=np.asarray(self.stretch_ratio, dtype=float),
            max_penetration=np.asarray(self.max_penetration, dtype=float),
        )


def model_errors(env, controller, models: Sequence[ModelEntry], steps: int | None = None,
                 observers: Sequence[Observer] = ()) -> ModelErrorTrace:
    """Run one episode of ``controller`` on ``env`` (reset first) and score ``models`` at every step
    (:class:`ModelErrors` observing :func:`~dirigid_suite.rollout.run_episode`).

    Args:
        env: a dirigid environment.
        controller: a controller instance; its ``phase`` property (if any), read before each call,
            labels the steps.
        models: the models to score (see :func:`paper_models`).
        steps: at most this many steps (default: the task's time limit); the episode may end sooner.
        observers: further observers of the episode (a progress bar).

    Returns:
        The per-step errors, with everything needed to plot and summarise them.
    """
    watched = Watched(controller)
    scorer = ModelErrors(env, models)
    run_episode(env, watched, steps=steps, observers=(scorer, *observers))
    return scorer.trace(watched.phases)

"""Observations along a short random rollout, shared by the controller tests."""

from __future__ import annotations

import functools

import numpy as np

import dirigid_suite


@functools.cache
def rollout_states(domain: str, task: str, count: int = 6, seed: int = 0, gripper: str | None = None):
    """``(scene, observations)``: ``count`` observations 4 random steps apart (object moved,
    stretched a little); cached per arguments."""
    kwargs = {"random": seed} if gripper is None else {"random": seed, "gripper": gripper}
    env = dirigid_suite.load(domain, task, task_kwargs=kwargs)
    rng = np.random.default_rng(seed)
    ts = env.reset()
    out = [ts.observation]
    size = env.action_spec().shape
    for _ in range(count - 1):
        for _ in range(4):
            ts = env.step(rng.uniform(-0.005, 0.005, size))
        out.append(ts.observation)
    return env.task.scene, tuple(out)

"""The suite's :class:`dm_control.mujoco.Physics`: a control step run substep by substep.

``dm_control.rl.control.Environment.step`` runs ``task.before_step``, ``physics.step(n_sub_steps)``,
``task.after_step``. The stock ``Physics.step`` hands all ``n_sub_steps`` to MuJoCo at once and raises
``PhysicsError`` on a divergence warning. The suite's tasks need two things inside that call, so
this subclass owns the substep loop:

- before each ``mj_step``, the task's gripper driver sets the state of that substep (the floating
  grippers' joint positions and velocities along the commanded motion, the arms' interpolated servo
  targets): :attr:`SubstepPhysics.substep_hook`, installed by the task when it binds the model;
- a divergence (MuJoCo's bad-acceleration/velocity/position warnings, after which it resets
  ``mjData``, or a non-finite acceleration) stops the loop and is reported in
  :attr:`SubstepPhysics.diverged`, so that the task ends the episode with ``unstable = True``
  instead of an exception.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco

# MuJoCo resets mjData after any of these; each ends the episode as unstable.
DIVERGENCE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQPOS,
)

#: ``hook(data, k, n)``: set the state of substep ``k`` (0-based) of ``n`` before its ``mj_step``.
SubstepHook = Callable[[mujoco.MjData, int, int], None]


def divergence_count(data: mujoco.MjData) -> int:
    """How many divergence warnings MuJoCo has raised on ``data`` so far (since its last reset)."""
    return int(sum(data.warning[w].number for w in DIVERGENCE_WARNINGS))


class SubstepPhysics(dm_mujoco.Physics):
    """A ``Physics`` whose :meth:`step` runs the task's per-substep hook and flags divergence.

    Why a subclass: the suite's control step is a loop of physics substeps with the gripper driver
    acting before each one, and a diverged simulation is an episode outcome (``unstable``), not an
    error; ``dm_control.rl.control.Environment`` reaches the physics only through
    ``physics.step(n_sub_steps)``, so that loop lives here (see the module docstring).

    Attributes:
        substep_hook: called as ``hook(data, k, n)`` before each substep; ``None``: plain substeps.
        diverged: whether the last :meth:`step` stopped on a divergence.
    """

    substep_hook: SubstepHook | None = None
    diverged: bool = False

    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` physics substeps, the hook before each; stop early on a divergence.

        No ``PhysicsError``: a divergence sets :attr:`diverged` and leaves the data as MuJoCo left it.
        """
        m, d = self.model.ptr, self.data.ptr
        warn0 = divergence_count(d)
        self.diverged = False
        for k in range(nstep):
            if self.substep_hook is not None:
                self.substep_hook(d, k, nstep)
            mujoco.mj_step(m, d)
            # MuJoCo resets the data on a bad acceleration: catch it, never continue silently.
            if divergence_count(d) != warn0 or not np.isfinite(d.qacc).all():
                self.diverged = True
                break

    def after_reset(self) -> None:
        """Nothing: the task's ``initialize_episode`` ends with a full ``mj_forward`` of the settled
        state. The stock forward with actuation disabled would leave in ``mjData`` the accelerations,
        actuator forces and contact forces of unactuated arms (the trajectory would not change:
        ``mj_forward`` leaves the solver's warm start alone, measured bit for bit)."""

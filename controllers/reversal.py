"""Damping of full-step oscillation: shrink the step when the command turns back.

Measured on ``rope.wrapping_cylinder`` with the stretching rows: held near gamma_t, the grippers
moved up and down at the full step bound on 89% of steps (the desired motion alternately points at
the cover points above and below the rope), with the task error flat. As in Rprop, each time a
command turns back against the previous one at (nearly) full step (cosine < -0.5 in the step
norm's metric, both over half the bound, the previous one relative to the shrunk bound) the allowed
step shrinks by ``shrink``; each step that does not turn back lets it grow again by ``1 / shrink``,
up to the whole step bound. The command is shrunk toward zero, or, when a row asks for motion
(backing off an obstacle, shortening a stretched path) so that zero is not feasible, toward the
least motion the constraints allow: the set's point nearest to zero. Both ends are feasible, so
every point between them is (convexity).

A reversal counts only while the object is taut (the caller says so: ``dirigid`` while gamma is over
the path rows' ``gamma_t``): the reversals of a slack object are the task's own corrections.
Measured (seeds 0-9, with the path rows on the path's own stretch): counting every reversal held
``rope.matching_zig_path`` at a mean final error of 0.41 m (every seed at 0.16 m or more, the last
targets never reached); counting them only while taut, 0.068 m, as without damping, while the rope
wrapping's full-step reversals fell from 35% of steps (worst seed, no damping) to 3.2%. Its cost:
held taut the rope is damped on about 90% of steps, and a call takes 0.8 more Gauss-Newton
iterations and 3 more model evaluations (rope wrapping, seed 0). Also measured and not kept:
on a slack object, counting a reversal from the second full-step reversal in a row (the zig path's
end turns back on 73-86% of its steps): the zig path's mean final error went from 0.086 to 0.187 m
(seeds 0-9), with 1.3% of steps reversing: damped, the grippers settle short of the last targets.
"""

from __future__ import annotations

import numpy as np

from controllers.projection import project
from controllers.reversal_kernels import scaled_norms_and_cosines


class ReversalDamper:
    """Per episode: the step scale in (0, 1] and the last command sent.

    Args:
        shrink: factor applied to the step scale on a reversal (1: off).
    """

    def __init__(self, shrink: float):
        self.shrink = float(shrink)
        self.reset()

    def reset(self) -> None:
        self.scale = 1.0
        self.previous: np.ndarray | None = None

    def __call__(self, dq: np.ndarray, cons, taut: bool = True) -> np.ndarray:
        """The command to send instead of ``dq`` ((6G,)), feasible for ``cons``; a reversal counts
        only when ``taut``. Remembered as sent: :meth:`propose` then :meth:`commit`."""
        out, scale = self.propose(dq, cons, taut)
        self.commit(out, scale)
        return out

    def propose(self, dq: np.ndarray, cons, taut: bool = True) -> tuple[np.ndarray, float]:
        """``(command, step scale)`` that :meth:`__call__` would send and keep for ``dq``, without
        changing the damper (a caller may weigh several commands first). The command is ``dq``
        itself (the same object) when it is not damped."""
        out, scale = dq, self.scale
        if self.shrink < 1.0 and self.previous is not None:
            step = cons.step
            norms, prev, cos = scaled_norms_and_cosines(np.ascontiguousarray(dq, float), self.previous, step.scale)
            # Only a full-step reversal counts (both commands over half the bound): small corrections
            # near a goal turn back too, and damping them stalled the last centimetres of a task.
            big = 0.5 * step.d_max
            floor = big * scale
            turned = taut and bool(np.any((cos < -0.5) & (norms > big) & (prev > floor)))
            scale = scale * self.shrink if turned else min(1.0, scale / self.shrink)
            if scale < 1.0:
                limit = scale * step.d_max
                factor = np.minimum(1.0, limit / np.maximum(norms, 1e-300))
                candidate = (dq.reshape(-1, 6) * factor[:, None]).ravel()
                if cons.feasible(candidate):
                    out = candidate
                else:
                    least, ok = project(np.zeros_like(dq), cons)
                    if ok:
                        candidate = least + scale * (dq - least)
                        if cons.feasible(candidate):
                            out = candidate
        return out, scale

    def commit(self, out: np.ndarray, scale: float) -> None:
        """Remember ``out`` as sent and ``scale`` as the step scale (a :meth:`propose` answer)."""
        self.scale = scale
        self.previous = out

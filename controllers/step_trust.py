"""A trust region on the step bound, judged by what the last step did to the task error.

The controller's model is first order and blind to friction, and the cover tasks' desired motion
only pulls cloth toward uncovered targets. Measured, with the stretching rows on:
``cloth.covering_two_cylinders`` (seed 2) reached a task error of 9 at step 70, then the grippers
kept moving at the full step bound while it rose to 67 (the pull toward the last targets dragged
covered cloth off the others); ``rope.wrapping_cylinder`` swung up and down at the full step on 96%
of steps with the task error flat (the desired motion alternately points at the targets above and
below the rope). In both the step the model trusts is longer than what it predicts well.

So, as a trust-region method judges its model by the outcome of the last step, the step bound
(translation and rotation alike) shrinks by ``shrink`` (one level) after every step that raised the
task error (by more than ``tolerance`` of itself) while the object is taut (``dirigid`` passes
``count_rise``: gamma over ``gamma_s - path_margin``), and grows back one level after ``patience``
steps in a row that did not, up to the whole bound. At the deepest level, ``patience`` rises in a
row give the whole bound back: the smallest step did not stop the rise, so the object drifts by
itself and the step's length is not the cause. Measured on ``cloth.covering_two_cylinders`` (seed
6): the bound sat at its floor from step 250 while the cloth slid off the cylinders, the grippers
at 2% of a step and the task error rising from 30 to 57; with the bound given back it ended at 23,
and the seeds 0-9 mean went from 19.4 to 15.9 (cone-only controller 13.8). The rope wrapping, the
pole and the zig path never meet the case (seeds 0-9: every record the same). Levels are powers
of ``shrink`` down to ``shrink ** levels``: a few discrete step sets, so that the conic solver set
up for each is re-used. A rise of
gamma is deliberately not a reason to shrink: measured on ``cloth.passing_single_pole`` (seeds 0, 1,
4, 6) that slowed the stretching rows' shortening too, and steps above gamma_s + 0.02 went from 10%
to 38%.

Also measured and not kept (seeds 0-9, against the default): judging a rise against the highest
error of the last five observations, with the rows relaxed to half and a quarter of their asked
shortening before none, brought the rope's full-step reversals back to 93% and the two cylinders'
mean final error to 24.0 (20.2), though the pole's fell to 15.9 (18.1). The zig path's match error
flips between two values near the goal (0.11 <-> 0.13 m as targets cross their cover distance),
which holds the bound near its floor there: its mean final error is 0.07 m against the cone-only
controller's 0.04. Two rules aimed at that did not change it (zig path, seeds 0-9, mean final
error): judging the sum of each target's gap beyond its cover distance, the task error without
its jumps, 0.07 m (0.10 m with the pair rows' lag ramped with stretch); no judging, and the whole
bound, once the task error is below the task's success threshold, 0.07 m with 20% of steps
reversing at full step. Without the trust region the zig path ends at 0.060 m, and with the
cone-only controller plus the trust region at 0.112 m: the zig path's last centimetres need both
the bound and the freedom the rows take away, while the trust region is what keeps
rope.wrapping_cylinder from swinging at full step on 96% of its steps. Counting rises only while
taut (seeds 0-9, on MuJoCo 4.2.0, mean final task error before -> after): the zig path's slack rope
0.097 -> 0.086 m (cone-only 0.052), the two cylinders 18.25 -> 14.44 (16.45), the pole 18.24 ->
18.27, the rope wrapping 13.16 (unchanged); the unseen one-gripper pole drag and drape on a box
(seeds 0-4) 0.054 -> 0.042 m and 2.24 -> 2.11. Measured and not kept, with the pair rows' lag
ramped on a slack object (see ``StretchRowParams.pair_follow``): a slack object's rise counted
from its fifth in a row (the zig path's, seeds 0 and 1, ran three at most). The zig path reached
0.044 m (seeds 0-9), but the one-gripper drag still ran off (seeds 0-4: 0.67-1.19 m): past its
goal (0.027 m at step 168, seed 0) the rope slid on round the pole, and the error kept rising
while the bound held the step at 2% of itself; the drape ended at 2.49-2.82.

Where ``cloth.covering_two_cylinders`` loses its cover (mean final task error 15.85 on seeds 0-9,
16.9 on seeds 10-29, against the cone-only controller's 13.83 and 13.84): the cloth is slack (gamma
1.03-1.08), so no rise counts, and the grippers pull at the full step while the error rises on 20
steps in a row (seed 0: 12.2 at step 175 -> 45 at step 195). The cover reached holds by itself:
with the grippers stopped there to the end, seed 0 ended at 15.1 (it ends at 23.5) and seed 7,
stopped at step 150, at 14.2 (32.1). At 2% of a step the grippers still dragged it off (seed 0:
24 -> 45 over 160 steps). Measured and not kept, a slack object's rises counted from the n-th in a
row (seeds 0-9, mean final error): n = 3, 21.4; n = 5, 22.1 (seeds 0-8); n = 3 with ten rises at the
floor before the bound comes back, 20.7. With the floor at ``shrink ** 20`` (a millionth of the
bound, the grippers held still) and no bound given back there: n = 3, 14.37 (x1.04 of the cone-only
controller, every acceptance line of seeds 0-9 held, the zig path 0.048 -> 0.030 m); n = 4, 15.47;
n = 5, 18.13. But n = 3 on seeds 10-29 gave 17.23 (+- 2.3), no better than the 16.9 without it: the
seeds 0-9 gain is the closed loop's scatter, not a cure. And the unseen scenes lost (seeds 0-4, mean
final error, without -> n = 3 / 4 / 5): the rope on a box edge 0.019 -> 0.038 / 0.062 / 0.070 m, the
one-gripper pole drag 0.042 -> 0.073 / 0.034 / 0.062 m, the drape on a box 1.81 -> 2.21 / 2.27 / 2.11.
"""

from __future__ import annotations

import dataclasses

from dirigid_suite.step_bound import StepBound


@dataclasses.dataclass
class StepTrust:
    """Per episode: the trust level (0: the whole step bound), the last task error seen and the rises
    in a row at the deepest level.

    Args:
        shrink: the bound's factor per level, in (0, 1]; 1 turns the trust region off.
        levels: the deepest level (the bound never goes below ``shrink ** levels`` of itself).
        patience: steps in a row that did not raise the task error before the bound grows one level.
        tolerance: a rise counts only above this fraction of the last error: the object settling by
            itself moves the error too (measured on the cloth pole task, seeds 5-9: with every rise
            counted the bound sat at its floor from step 60 on while the resting cloth crept the
            error up by about 4e-5 of itself per step, and the task error stayed at 23). Seeds 0-9,
            mean final task error at 1e-4 / 1e-3: cloth pole 19.9 / 18.1, two cylinders 21.3 / 20.2,
            rope wrapping 13.7 / 13.4, zig path 0.07 / 0.07 (cone-only controller: 17.1, 16.7,
            12.9, 0.04).
    """

    shrink: float
    levels: int
    patience: int
    tolerance: float = 0.0
    level: int = 0
    calm: int = 0
    last_error: float | None = None
    floor_rises: int = 0

    def reset(self) -> None:
        self.level, self.calm, self.last_error, self.floor_rises = 0, 0, None, 0

    @property
    def scale(self) -> float:
        """The fraction of the step bound allowed now, in (0, 1]."""
        return self.shrink**self.level

    def update(self, observation: dict, count_rise: bool = True) -> float:
        """Judge the step that led to ``observation`` (its ``task_error``) and return the scale for
        the next command. A rise shrinks the bound only when ``count_rise`` (``dirigid``: while the
        object is taut); otherwise the step counts as calm. An observation without a task error (a
        user's own dict) leaves the level as it is."""
        if self.shrink >= 1.0 or "task_error" not in observation:
            return self.scale
        error = float(observation["task_error"])
        if self.last_error is not None:
            if count_rise and error > self.last_error * (1.0 + self.tolerance):
                if self.level >= self.levels:
                    # At the floor and still rising: the step's length is not the cause (the object
                    # drifts by itself); after patience such rises, the whole bound again.
                    self.floor_rises += 1
                    if self.floor_rises >= self.patience:
                        self.level, self.floor_rises = 0, 0
                else:
                    self.level = self.level + 1
                self.calm = 0
            else:
                self.floor_rises = 0
                self.calm += 1
                if self.calm >= self.patience:
                    self.level, self.calm = max(self.level - 1, 0), 0
        self.last_error = error
        return self.scale

    def bound(self, step: StepBound) -> StepBound:
        """``step`` scaled to the current level (translation and rotation alike)."""
        s = self.scale
        if s >= 1.0:
            return step
        return dataclasses.replace(step, d_max=step.d_max * s, max_rotation=step.max_rotation * s)

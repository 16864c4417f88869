"""Each pair row corrected by its own last prediction error (beyond the paper).

A pair row (:func:`controllers.stretching_rows.pair_rows`) bounds the model-predicted change of a
pair's length, ``dl = -a . dq``. Measured on ``cloth.passing_single_pole``, that prediction is most
wrong where it matters: above gamma 1.17 the edge next to a grasp was predicted to shorten by 0.8 mm
per step while it lengthened by 0.02 mm (its length is set by the cloth's tension), so with every
row met gamma sat at 1.19-1.21 for 13-37 steps of a run (7 of the 96 robustness lines failed).

So, as offset-free tracking does with a disturbance it cannot model, the controller remembers each
pair row's prediction for the command it sent, and on the next step adds what the pair actually
lengthened beyond that prediction (``observed dl - predicted dl``, when positive, times ``gain``) to
the row's right-hand side: the row then asks for that much more shortening, up to ``OBSERVE_CAP``
(:data:`controllers.stretching_rows.OBSERVE_CAP`) of the step bound along the row. A pair that
followed its prediction, or shortened more, gets no correction; a pair not among the last step's
rows starts without one. ``dirigid`` corrects only while the object is taut (gamma over
``gamma_s - path_margin``, as the reversal damping and the trust region act): measured with the
correction always on (seeds 0-9), the zig path's slack rope, whose pairs slide beyond their
predictions on the table without stretching, went from 0.043 to 0.080 m (cone-only 0.052), with
its rows relaxed on 741 of 5500 steps.

The prediction compared is the one for the grippers' motion that happened, read from the two
observations' gripper poses: an arm's grippers follow a command only as well as its inverse
kinematics does, and a caller may send something other than the controller's command (a recorded
rollout replayed state by state, as ``tools/bench_controllers.py`` does). Where the grippers moved
by the command sent, to rounding (1e-9 m or rad), the command itself is used, so a floating-gripper
closed loop does not pick up the pose's round-off.
"""

from __future__ import annotations

import numpy as np

from controllers.observer_kernels import pair_lengths, prediction_errors

EXECUTED_TOL = 1e-9  # [m, rad]: grippers within this of the command sent moved by it


class PairObserver:
    """Per episode: the last step's pair rows, their lengths and the command sent.

    Args:
        gain: the fraction of the last prediction error added to a row (0: off).
        num_points: P, the object's points (a pair ``i < j`` is keyed ``i P + j``).
    """

    def __init__(self, gain: float, num_points: int):
        self.gain, self.num_points = float(gain), int(num_points)
        self.reset()

    def reset(self) -> None:
        self._last: tuple | None = None

    def offsets(self, observation: dict) -> dict[int, float] | None:
        """``{i P + j: correction [m]}`` for the pairs of the last step's rows that lengthened more
        than predicted, at the new ``observation`` (its ``points`` (P, 3) [m] and gripper poses);
        None when there is nothing to correct."""
        if self._last is None:
            return None
        pairs, rows, before, dq, pos, quat = self._last
        points = np.ascontiguousarray(observation["points"], float)
        error = prediction_errors(points, pairs, before, rows, dq, pos, quat,
                                  np.ascontiguousarray(observation["gripper_pos"], float),
                                  np.ascontiguousarray(observation["gripper_quat"], float), EXECUTED_TOL)
        n = self.num_points
        return {i * n + j: self.gain * e
                for (i, j), e in zip(pairs.tolist(), error.tolist(), strict=True) if e > 0.0}

    def record(self, stretch, observation: dict, dq: np.ndarray) -> None:
        """Remember the pair rows of ``stretch`` (a :class:`~controllers.stretching_rows.StretchRows`
        or None), the pairs' lengths and the gripper poses at ``observation`` and the command sent
        ``dq`` (6G,)."""
        self._last = None
        if self.gain <= 0.0 or stretch is None or stretch.pairs is None:
            return
        mask = stretch.pairs[:, 0] >= 0  # the pair rows (a path row's pair is (-1, -1))
        if not mask.any():
            return
        pairs = stretch.pairs[mask]  # boolean indexing: new C-contiguous arrays
        before = pair_lengths(np.ascontiguousarray(observation["points"], float), pairs)
        self._last = (pairs, stretch.rows[mask], before, np.array(dq, float),
                      np.array(observation["gripper_pos"], float), np.array(observation["gripper_quat"], float))

"""The per-gripper step bound: one definition for the task's clipping and every controller.

A gripper's command ``dq_g = [dx_g, dth_g]`` (metres, radians per control step) is bounded twice:

- the authors' step norm (UM-ARM-Lab smmap, ``GripperVelocityDotProduct``), rotation weighted by
  ``w`` (default 1/20): ``|dq_g|_W = sqrt(|dx_g|^2 + (w |dth_g|)^2) <= d_max``. With the plain norm
  0.01 rad used a whole 0.01 step, and measured commands became almost pure rotation.
- a wrist-speed bound on rotation alone: ``|dth_g| <= max_rotation``. With the weighted norm alone
  the benchmark's least-squares answer asked for up to 0.2 rad per step (20 rad/s) and flung the
  rope; a real iiwa's last joint turns at about 3 rad/s, i.e. 0.03 rad per 0.01 s step.

Both are second-order cones, so the feasible step set stays convex. NumPy only (a leaf module).
"""

from __future__ import annotations

import dataclasses

import numpy as np

ROTATION_WEIGHT = 1.0 / 20.0  # authors' code: rotation counts 1/20 of translation in the step norm
MAX_ROTATION = 0.03  # [rad per control step]: about 3 rad/s at 0.01 s, an iiwa wrist's speed


@dataclasses.dataclass(frozen=True)
class StepBound:
    """The feasible step set of one gripper: ``|[dx, w dth]| <= d_max`` and ``|dth| <= max_rotation``.

    Attributes:
        d_max: bound on the weighted step norm [m per control step].
        rotation_weight: ``w`` [m/rad], the weight of rotation in the step norm.
        max_rotation: bound on the rotation alone [rad per control step].
    """

    d_max: float
    rotation_weight: float = ROTATION_WEIGHT
    max_rotation: float = MAX_ROTATION

    def __post_init__(self) -> None:
        for name in ("d_max", "rotation_weight", "max_rotation"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"step bound: {name} must be positive and finite, got {value!r}")

    @property
    def scale(self) -> np.ndarray:
        """(6,) ``[1, 1, 1, w, w, w]``: ``|scale * dq_g|`` is the weighted step norm."""
        w = self.rotation_weight
        return np.array([1.0, 1.0, 1.0, w, w, w])

    @property
    def rotation_radius(self) -> float:
        """The rotation bound in weighted units: ``w * max_rotation`` [m]."""
        return self.rotation_weight * self.max_rotation

    def norms(self, dq: np.ndarray) -> np.ndarray:
        """(G,) weighted step norms of the (6G,) command [m]."""
        c = np.asarray(dq, float).reshape(-1, 6)
        return np.sqrt(np.einsum("gk,gk->g", c[:, :3], c[:, :3])
                       + self.rotation_weight**2 * np.einsum("gk,gk->g", c[:, 3:], c[:, 3:]))

    def rotations(self, dq: np.ndarray) -> np.ndarray:
        """(G,) rotation magnitudes ``|dth_g|`` of the (6G,) command [rad]."""
        rot = np.asarray(dq, float).reshape(-1, 6)[:, 3:]
        # np.linalg.norm's formula, bit for bit, without its dispatch (this runs several times per
        # controller call).
        return np.sqrt(np.add.reduce(rot * rot, axis=1))

    def margins(self, dq: np.ndarray) -> np.ndarray:
        """(2G,) signed excesses (> 0: violated) of the weighted norm per gripper [m], then of the
        rotation bound [rad]."""
        return np.concatenate([self.norms(dq) - self.d_max, self.rotations(dq) - self.max_rotation])

    def violation(self, dq: np.ndarray) -> np.ndarray:
        """(2G,) non-negative violations: the weighted norm per gripper, then the rotation bound."""
        return np.maximum(self.margins(dq), 0.0)

    def clip(self, dq: np.ndarray) -> np.ndarray:
        """The (6G,) command moved into the step set: each gripper's rotation capped at
        ``max_rotation`` (direction kept), then its whole 6-vector scaled down to weighted norm
        ``d_max`` (the authors' ``ClampGripperPoseDeltas``). A command inside is returned unchanged."""
        c = np.asarray(dq, float).reshape(-1, 6).copy()
        rot = np.linalg.norm(c[:, 3:], axis=1)
        c[:, 3:] *= np.where(rot > self.max_rotation, self.max_rotation / np.maximum(rot, 1e-300), 1.0)[:, None]
        norms = self.norms(c)
        c *= np.where(norms > self.d_max, self.d_max / np.maximum(norms, 1e-300), 1.0)[:, None]
        return c.ravel()

    def project(self, dq: np.ndarray) -> np.ndarray:
        """The (6G,) command nearest to ``dq`` in the weighted metric ``|scale * (x - dq)|`` within
        the step set (exact: per gripper the projection onto a ball intersected with a cylinder)."""
        c = np.asarray(dq, float).reshape(-1, 6) * self.scale
        out = np.empty_like(c)
        d, rho = self.d_max, min(self.rotation_radius, self.d_max)
        for g, z in enumerate(c):
            t, r = z[:3], z[3:]
            a, b = float(np.linalg.norm(t)), float(np.linalg.norm(r))
            # Reduce to the quarter plane (a, b) = (|t|, |r|): project onto {a^2 + b^2 <= d^2, b <= rho}.
            # The ball's (radial) projection is the answer when it keeps b <= rho; otherwise b = rho
            # is tight and a is cut to the ball's edge there (the cylinder's projection, or the corner).
            f = min(1.0, d / np.hypot(a, b)) if a or b else 1.0
            if b * f <= rho:
                a_new, b_new = a * f, b * f
            else:
                a_new, b_new = min(a, float(np.sqrt(max(d * d - rho * rho, 0.0)))), rho
            out[g, :3] = t * (a_new / a) if a > 0 else 0.0
            out[g, 3:] = r * (b_new / b) if b > 0 else 0.0
        return (out / self.scale).ravel()

    def contains(self, dq: np.ndarray, tol: float = 1e-9) -> bool:
        return bool(np.all(self.violation(dq) <= tol))

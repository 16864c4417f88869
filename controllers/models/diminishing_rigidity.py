"""Diminishing rigidity, the benchmark model (Berenson, IROS 2013).

    dp_i = sum_g ( exp(-k_t rho_ig) dx_g  +  exp(-k_r rho_ig) (dth_g x r_ig) )

Linear in the command, with no normalisation across grippers (as in the authors' code: a point held
by one gripper still feels ``exp(-k_t rho)`` of the other gripper's motion) and no obstacle
projection. The state therefore reduces to one ``(3P, 6G)`` Jacobian.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from controllers.models.grasp_geometry import GeometryView, GraspGeometry, check_commands, check_gain

# Authors' parameter files: (k_t, k_r) per object kind.
DIMINISHING_DEFAULTS: dict[str, tuple[float, float]] = {"rope": (10.0, 10.0), "cloth": (14.0, 14.0)}


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class DiminishingRigidityState(GeometryView):
    """The diminishing-rigidity model at one state.

    Attributes (to be read, not written):
        geometry: the shared :class:`GraspGeometry` (its ``points``, ``theta``, ``rho``, ``closest``,
            ``d`` and ``r`` are also attributes of the state).
        w_t: ``(P, G)`` translational rigidity ``exp(-k_t rho_ig)``.
        w_r: ``(P, G)`` rotational rigidity ``exp(-k_r rho_ig)``.
        J: ``(3P, 6G)`` Jacobian: ``dp.ravel() = J @ dq``; rows ``3i..3i+2`` are point ``i``, columns
            ``6g..6g+2`` are ``dx_g`` and ``6g+3..6g+5`` are ``dth_g`` (world frame).
    """

    geometry: GraspGeometry
    w_t: np.ndarray
    w_r: np.ndarray
    J: np.ndarray

    @classmethod
    def build(cls, geometry: GraspGeometry, k_t: float, k_r: float) -> DiminishingRigidityState:
        num_p, num_g = geometry.topology.closest.shape
        w_t = geometry.topology.decay(k_t)
        w_r = geometry.topology.decay(k_r)
        jac = np.zeros((num_p, 3, num_g, 6))
        for k in range(3):
            jac[:, k, :, k] = w_t
        jac[..., 3:] = geometry.rotation_map(w_r).reshape(num_p, 3, num_g, 3)
        return cls(geometry, w_t, w_r, jac.reshape(3 * num_p, 6 * num_g))

    def jacobian(self) -> np.ndarray:
        """``(3P, 6G)`` Jacobian ``J``."""
        return self.J

    def predict(self, dq) -> np.ndarray:
        """Predicted displacement ``(P, 3)`` [m] for one command ``dq`` ``(6G,)``."""
        c = check_commands(dq, self.geometry.num_grippers, batch=False)
        return (self.J @ c.reshape(-1)).reshape(-1, 3)

    def predict_batch(self, dqs) -> np.ndarray:
        """Predicted displacements ``(N, P, 3)`` [m] for commands ``dqs`` ``(N, 6G)``."""
        c = check_commands(dqs, self.geometry.num_grippers, batch=True)
        num_n = c.shape[0]
        return (c.reshape(num_n, self.J.shape[1]) @ self.J.T).reshape(num_n, self.geometry.num_points, 3)


@dataclasses.dataclass(frozen=True)
class DiminishingRigidity:
    """Berenson's diminishing-rigidity model.

    Attributes:
        k_t: [1/m] decay of translational rigidity with rest geodesic distance.
        k_r: [1/m] decay of rotational rigidity.

    Defaults are the rope's; :meth:`rope`, :meth:`cloth` and :meth:`for_object` use the authors'
    values (:data:`DIMINISHING_DEFAULTS`). Both must be finite and non-negative.
    """

    k_t: float = 10.0
    k_r: float = 10.0

    DEFAULTS: ClassVar[dict[str, tuple[float, float]]] = DIMINISHING_DEFAULTS

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, check_gain(f.name, getattr(self, f.name)))

    @classmethod
    def for_object(cls, kind: str) -> DiminishingRigidity:
        """The default parameters for an object ``kind`` (``"rope"`` or ``"cloth"``)."""
        if kind not in DIMINISHING_DEFAULTS:
            raise ValueError(f"no default diminishing-rigidity parameters for {kind!r}")
        k_t, k_r = DIMINISHING_DEFAULTS[kind]
        return cls(k_t=k_t, k_r=k_r)

    @classmethod
    def rope(cls) -> DiminishingRigidity:
        """``k_t = k_r = 10``."""
        return cls.for_object("rope")

    @classmethod
    def cloth(cls) -> DiminishingRigidity:
        """``k_t = k_r = 14``."""
        return cls.for_object("cloth")

    def prepare(
        self, points, rest_geodesic, grasped: Sequence, gripper_pos, gripper_rot, obstacles=None
    ) -> DiminishingRigidityState:
        """The model at one state; arguments as :meth:`DirectionalRigidity.prepare`.

        ``obstacles`` is accepted so both models share one signature, and ignored: the benchmark
        has no obstacle projection.
        """
        geometry = GraspGeometry.compute(points, rest_geodesic, grasped, gripper_pos, gripper_rot)
        return DiminishingRigidityState.build(geometry, self.k_t, self.k_r)

    def jacobian(self, points, rest_geodesic, grasped, gripper_pos, gripper_rot) -> np.ndarray:
        """``(3P, 6G)`` Jacobian at this state (the model is linear in ``dq``)."""
        return self.prepare(points, rest_geodesic, grasped, gripper_pos, gripper_rot).J

    def predict(
        self, points, rest_geodesic, grasped, gripper_pos, gripper_rot, dq, obstacles=None
    ) -> np.ndarray:
        """Predicted displacement ``(P, 3)`` [m] for one command ``dq`` ``(6G,)``."""
        return self.prepare(points, rest_geodesic, grasped, gripper_pos, gripper_rot).predict(dq)

    def predict_batch(
        self, points, rest_geodesic, grasped, gripper_pos, gripper_rot, dqs, obstacles=None
    ) -> np.ndarray:
        """Predicted displacements ``(N, P, 3)`` [m] for commands ``dqs`` ``(N, 6G)``."""
        return self.prepare(points, rest_geodesic, grasped, gripper_pos, gripper_rot).predict_batch(dqs)

"""Material and simulation parameters of the deformable objects: the one place where they are set.

Every value here was chosen once for physical plausibility and numerical robustness (the comments
say what was measured) and is never tuned per task or per controller. Changing a
value changes every task that uses the material.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class Material:
    """Parameters of a flex object and of the physics that simulates it.

    Attributes:
        radius: collision radius of a rope vertex / half-thickness of the cloth [m]. For a rope it
            must stay strictly below half the vertex spacing (MuJoCo rejects overlapping vertices).
        mass: total mass [kg].
        young: Young's modulus of the flex elasticity [Pa] (rope: bending and twist; cloth: membrane
            and bending through ``elastic2d="both"``).
        poisson: Poisson ratio.
        thickness: elastic thickness [m] (cloth shell; rope cross-section scale).
        edge_solref: ``solref`` of the edge-length equality constraints (rope only): stiff, so that
            gravity alone does not stretch the rope; stretch comes from the grippers.
        damping: joint damping of every vertex degree of freedom [N s/m] (drag on absolute motion).
        elastic_damping: damping of the flex elasticity [s] (stiffness-proportional: internal, it
            does not resist rigid motion).
        friction: sliding friction against obstacles.
        selfcollide: MuJoCo flex self-collision mode ("none" or "auto").
        timestep: physics time step [s]; a control step of 0.01 s is split into substeps of this.
        tear_strain: an edge longer than ``tear_strain`` times its rest length counts as torn.
        grasp_solref, grasp_solimp: ``solref`` / ``solimp`` of the equality constraints attaching
            grasped vertices to a gripper: as stiff as the edges, so that tension is not hidden in the
            grasp (a grasped vertex lags its gripper by < 0.5 mm per centimetre of motion).
        settle_time: simulated time [s] given to the object at reset, grippers still, to come to rest.
    """

    radius: float
    mass: float
    young: float
    poisson: float
    thickness: float
    edge_solref: tuple[float, float] | None
    damping: float
    elastic_damping: float
    friction: float
    selfcollide: str
    timestep: float
    tear_strain: float
    grasp_solref: tuple[float, float]
    grasp_solimp: tuple[float, float, float]
    settle_time: float


MATERIALS: dict[str, Material] = {
    # A 1 cm-class rope. young 3e4: bends and folds when pushed (1e6 behaves like a rubber rod);
    # friction 0.5: at 1.0 a dragged rope chatters vertically. dt 0.002: at >= 0.005 an overstretched
    # rope strains one or two edges instead of stretching uniformly.
    "rope": Material(
        radius=0.005,
        mass=0.1,
        young=3e4,
        poisson=0.3,
        thickness=0.01,
        edge_solref=(0.002, 1.0),
        damping=0.002,
        elastic_damping=0.0,
        friction=0.5,
        selfcollide="none",
        timestep=0.002,
        tear_strain=1.3,
        grasp_solref=(0.002, 1.0),
        grasp_solimp=(0.99, 0.999, 0.001),
        settle_time=1.0,
    ),
    # A cotton-like sheet: membrane and bending elasticity (young 5e6: hanging under its own weight
# it strains 0.5%; at 5e5 it strained 2.5%, for the same cost), self-collision on (a fold must not pass
    # through itself), dt 0.005 (0.8-2 s wall per simulated second at 15x15-20x20 vertices).
    "cloth": Material(
        radius=0.002,
        mass=0.1,
        young=5e6,
        poisson=0.3,
        thickness=0.001,
        edge_solref=None,
        damping=0.001,
        elastic_damping=0.0,
        friction=0.5,
        selfcollide="auto",
        timestep=0.005,
        tear_strain=1.5,
        grasp_solref=(0.002, 1.0),
        grasp_solimp=(0.99, 0.999, 0.001),
        settle_time=1.5,
    ),
}


def material_for(kind: str, name: str = "") -> Material:
    """The material called ``name``, or the default one of the object ``kind`` when ``name`` is empty."""
    key = name or kind
    if key not in MATERIALS:
        raise ValueError(f"unknown material {key!r}; known: {sorted(MATERIALS)}")
    return MATERIALS[key]

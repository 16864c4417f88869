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
        cone, impratio: MuJoCo's friction cone (``"pyramidal"`` or ``"elliptic"``) and the ratio of
            frictional to normal constraint impedance: an elliptic cone with a high ``impratio`` makes
            static friction hold, so a rope wrapped taut round an obstacle does not creep round it.
        tear_window: control steps over which the largest edge strain must stay above
            ``tear_strain`` for the object to count as torn (a sustained overstretch under load, not
            a one-step contact spike).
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
    cone: str = "pyramidal"
    impratio: float = 1.0
    tear_window: int = 5


MATERIALS: dict[str, Material] = {
    # A 1 cm-class rope. young 3e4: bends and folds when pushed (1e6 behaves like a rubber rod);
    # friction 0.5: at 1.0 a dragged rope chatters vertically.
    # dt 0.001: held taut (about 18 N), the rope's highest sideways mode has omega = 2 sqrt(T/(m l))
    # ~ 1040 rad/s, integrated explicitly through the frozen constraint direction and stable only for
    # dt omega < 2: at 0.002 (2.08) a taut rope rang at metres per second with the grippers still and
    # a pull-apart stretch went into one edge (2.76 against a median of 1.71; at 0.001 every edge
    # 1.79). damping 0.05 (0.02 left vertices creeping at > 0.02 m/s); an elliptic friction cone with
    # impratio 100 stops the friction creep round a cylinder that remains at 0.001.
    "rope": Material(
        radius=0.005,
        mass=0.1,
        young=3e4,
        poisson=0.3,
        thickness=0.01,
        edge_solref=(0.002, 1.0),
        damping=0.05,
        elastic_damping=0.0,
        friction=0.5,
        selfcollide="none",
        timestep=0.001,
        tear_strain=1.3,
        grasp_solref=(0.002, 1.0),
        grasp_solimp=(0.99, 0.999, 0.001),
        settle_time=1.0,
        cone="elliptic",
        impratio=100.0,
    ),
    # A cotton-like sheet: membrane and bending elasticity (young 5e6: hanging under its own weight
# it strains 0.5%; at 5e5 it strained 2.5%, for the same cost), self-collision on (a fold must not pass
    # through itself). dt 0.0025 and an elliptic friction cone (impratio 30): held taut against the
    # pole with the grippers still, the top edge chattered at up to 0.45 m/s with the pyramidal
    # cone; what remained with impratio 100 was an 80 Hz stick-slip limit cycle at the pole (0.1 mm,
    # tied to the time step, not a slide), gone at impratio <= 30 (p95 speed 0.008-0.010 m/s).
    # damping 0.003 (was 0.001) settles a hanging part's swing in about a second.
    "cloth": Material(
        radius=0.002,
        mass=0.1,
        young=5e6,
        poisson=0.3,
        thickness=0.001,
        edge_solref=None,
        damping=0.003,
        elastic_damping=0.0,
        friction=0.5,
        selfcollide="auto",
        timestep=0.0025,
        tear_strain=1.5,
        grasp_solref=(0.002, 1.0),
        grasp_solimp=(0.99, 0.999, 0.001),
        settle_time=1.5,
        cone="elliptic",
        impratio=30.0,
    ),
}


def material_for(kind: str, name: str = "") -> Material:
    """The material called ``name``, or the default one of the object ``kind`` when ``name`` is empty."""
    key = name or kind
    if key not in MATERIALS:
        raise ValueError(f"unknown material {key!r}; known: {sorted(MATERIALS)}")
    return MATERIALS[key]

"""Build the MJCF of a scene from its :class:`~dirigid_suite.spec.SceneSpec`.

The static look and contact classes come from ``assets/mjcf/common/scene_base.xml`` and the gripper
from ``assets/mjcf/grippers/floating_gripper.xml``; obstacles, grippers, the flex object and the
grasp constraints are added from the spec.
:func:`build_physics` compiles it into a :class:`~dirigid_suite.physics.SubstepPhysics`.

Grippers are driven bodies, not mocap bodies: each has three slide joints and a ball joint whose
position *and velocity* the gripper driver prescribes every substep, a large mass and gravity
compensation. Grasped vertices are attached to it by stiff ``connect`` equalities. (To a mocap
gripper, which MuJoCo gives no velocity, the same constraint lagged 4 mm per centimetre of motion,
because its damping fights the motion; to a driven gripper it lags under 0.5 mm.)

Naming (relied on by the task): obstacle geoms are ``obstacle/<name>``; gripper ``g`` is the body
``gripper<g>`` with joints ``gripper<g>/slide_{x,y,z}`` and ``gripper<g>/rot`` and geoms
``gripper<g>/<geom>``; the flex is ``object`` with vertex bodies ``object_<i>``; grasp equalities are
``grasp<g>_<i>``.
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET

import numpy as np

from dirigid_suite import assets
from dirigid_suite.materials import Material, material_for
from dirigid_suite.physics import SubstepPhysics
from dirigid_suite.spec import ObjectSpec, SceneSpec

OBJECT_NAME = "object"


def _fmt(values) -> str:
    return " ".join(f"{float(v):.10g}" for v in np.atleast_1d(values))


def _rope_quat(axis) -> np.ndarray:
    """Quaternion (wxyz) turning the flex grid's x axis onto ``axis``."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    x = np.array([1.0, 0.0, 0.0])
    c = float(np.dot(x, a))
    if c < -1 + 1e-12:
        return np.array([0.0, 0.0, 0.0, 1.0])
    v = np.cross(x, a)
    q = np.array([1.0 + c, *v])
    return q / np.linalg.norm(q)


def _flexcomp(obj: ObjectSpec, mat: Material) -> ET.Element:
    spacing = obj.spacing
    if obj.kind == "rope":
        count, step = f"{obj.count[0]} 1 1", f"{spacing[0]:.10g} 1 1"
        quat = _rope_quat(obj.axis)
    else:
        count, step = f"{obj.count[0]} {obj.count[1]} 1", f"{spacing[0]:.10g} {spacing[1]:.10g} 1"
        quat = np.array([1.0, 0.0, 0.0, 0.0])
    flex = ET.Element(
        "flexcomp",
        name=OBJECT_NAME,
        type="grid",
        dim="1" if obj.kind == "rope" else "2",
        count=count,
        spacing=step,
        pos=_fmt(obj.center),
        quat=_fmt(quat),
        radius=f"{mat.radius:.10g}",
        mass=f"{mat.mass:.10g}",
        material=obj.kind,
    )
    edge = ET.SubElement(flex, "edge")  # edge stiffness/damping: not with the discrete integrator
    if mat.edge_solref is not None:
        edge.set("equality", "true")
        edge.set("solref", _fmt(mat.edge_solref))
    elastic = ET.SubElement(
        flex, "elasticity", young=f"{mat.young:.10g}", poisson=f"{mat.poisson:.10g}",
        thickness=f"{mat.thickness:.10g}", damping=f"{mat.elastic_damping:.10g}",
    )
    if obj.kind == "cloth":
        elastic.set("elastic2d", "both")
    ET.SubElement(
        flex, "contact", condim="3", friction=f"{mat.friction:.10g} 0.005 0.0001",
        selfcollide=mat.selfcollide, solref="0.004 1", solimp="0.9 0.95 0.001",
    )
    return flex


def _obstacle_geom(ob) -> ET.Element:
    attrs = {"name": f"obstacle/{ob.name}", "class": ob.style, "pos": _fmt(ob.pos), "quat": _fmt(ob.quat)}
    if ob.kind == "halfspace":
        attrs.update(type="plane", size="0 0 0.05")
    else:
        attrs.update(type=ob.kind, size=_fmt(ob.size))
    return ET.Element("geom", attrs)


def _gripper_body(index: int, pos, quat) -> ET.Element:
    template = ET.parse(assets.path("grippers", "floating_gripper.xml")).getroot()
    body = copy.deepcopy(template.find("./worldbody/body[@name='gripper']"))
    prefix = f"gripper{index}"
    body.set("name", prefix)
    body.set("pos", _fmt(pos))
    body.set("quat", _fmt(quat))
    body.set("gravcomp", "1")
    for el in body.iter():
        if el is not body and el.get("name"):
            el.set("name", f"{prefix}/{el.get('name')}")
    # Heavy, so that the grasp constraints' reaction barely disturbs the prescribed motion.
    body.insert(0, ET.Element("inertial", pos="0 0 0", mass="50", diaginertia="1 1 1"))
    for k, axis in enumerate(("1 0 0", "0 1 0", "0 0 1")):
        body.insert(1 + k, ET.Element("joint", name=f"{prefix}/slide_{'xyz'[k]}", type="slide", axis=axis,
                                      damping="0", armature="0"))
    body.insert(4, ET.Element("joint", name=f"{prefix}/rot", type="ball", damping="0"))
    return body


def build_mjcf(spec: SceneSpec) -> str:
    """The MJCF text of ``spec`` with floating (kinematically driven) grippers."""
    mat = material_for(spec.object.kind, spec.object.material)
    root = ET.parse(assets.path("common", "scene_base.xml")).getroot()
    root.set("model", spec.name)
    option = root.find("option")
    option.set("timestep", f"{mat.timestep:.10g}")
    option.set("cone", mat.cone)
    option.set("impratio", f"{mat.impratio:.10g}")
    world = root.find("worldbody")
    for ob in spec.obstacles:
        world.append(_obstacle_geom(ob))
    for g, grip in enumerate(spec.grippers):
        world.append(_gripper_body(g, grip.pos, grip.quat))
    world.append(_flexcomp(spec.object, mat))
    equality = ET.SubElement(root, "equality")
    for g, grip in enumerate(spec.grippers):
        for i in grip.grasped:
            ET.SubElement(
                equality, "connect", name=f"grasp{g}_{i}", body1=f"{OBJECT_NAME}_{i}", body2=f"gripper{g}",
                anchor="0 0 0", solref=_fmt(mat.grasp_solref), solimp=_fmt(mat.grasp_solimp),
            )
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def build_physics(spec: SceneSpec) -> SubstepPhysics:
    """The compiled scene of ``spec`` with floating grippers."""
    return SubstepPhysics.from_xml_string(build_mjcf(spec))

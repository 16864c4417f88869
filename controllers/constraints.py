"""The constraints of the paper's Eq. 1, at one state.

- step bound, per gripper: the authors' weighted step norm ``|[dx_g, w dth_g]| <= D_max`` and a
  wrist-speed bound ``|dth_g| <= max_rotation`` (:class:`dirigid_suite.step_bound.StepBound`);
- collision (Eq. 10, linearised): ``l_g + n_g . dx_g >= l_c`` with ``l_g`` the distance of gripper
  ``g``'s geometry to its nearest obstacle and ``n_g`` the normal from that obstacle toward it;
- stretching cone (Eq. 12-13), when ``gamma > gamma_s``: ``u_gk . v_g >= s_s |v_g|`` for all
  ``k != g``, where ``v_g = dx_g + dth_g x (p_Ig - x_g)`` is the motion of ``I_g``, the point held
  by ``g`` nearest (in rest geodesic) to gripper ``k``'s grasp, and ``u_gk`` the unit tangent at
  ``p_Ig`` of the rest geodesic from ``I_g`` toward ``I_k``.

Everything is linear in ``dq`` except the ball and the cone; :meth:`ConstraintSet.violation` checks
the exact set, :meth:`ConstraintSet.polyhedral` gives an inner approximation (cone -> inscribed
pyramid) for QP-based projections.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from controllers.constraint_kernels import cone_arrays, constraint_margins
from controllers.motion import point_motion_map, skew, vector_norms
from controllers.rest_paths import grasp_pairs
from controllers.stretching_rows import StretchRowParams, StretchRows, is_taut, pair_rows, path_rows
from dirigid_suite.step_bound import StepBound

__all__ = ["Cone", "ConstraintSet", "build_constraints", "point_motion_map", "skew"]


@dataclasses.dataclass(frozen=True)
class Cone:
    """One stretching cone on gripper ``g``: ``axis . (A dq_g) >= cos_half |A dq_g|``.

    ``origin`` is ``p_Ig`` (world, for drawing), ``motion_map`` ``A`` (3, 6) maps gripper ``g``'s
    command to ``v_g``.
    """

    gripper: int
    other: int
    point: int
    origin: np.ndarray
    axis: np.ndarray
    motion_map: np.ndarray
    cos_half: float


@dataclasses.dataclass(frozen=True)
class ConstraintSet:
    """The exact feasible set at one state.

    Attributes:
        num_grippers: G.
        step: the per-gripper step bound (weighted norm and rotation bound).
        collision_normal: (G, 3) unit normals ``n_g``; collision_rhs: (G,) ``b_g`` in ``n_g . dx_g >= b_g``.
        cones: the active stretching cones (empty when ``gamma <= gamma_s``).
        stretching_active: whether ``gamma > gamma_s``.
        link_rows, link_rhs: (R, 6G), (R,) the arm links' collision rows ``A dq >= b`` (arm mode;
            empty with floating grippers).
        stretch: the stretching rows beyond the paper (:mod:`controllers.stretching_rows`; empty for
            the paper's cone-only controller).
    """

    num_grippers: int
    step: StepBound
    collision_normal: np.ndarray
    collision_rhs: np.ndarray
    cones: tuple[Cone, ...]
    stretching_active: bool
    link_rows: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))
    link_rhs: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    stretch: StretchRows | None = None

    @property
    def d_max(self) -> float:
        """The bound on each gripper's weighted step norm [m]."""
        return self.step.d_max

    @functools.cached_property
    def _extra(self) -> tuple[np.ndarray, np.ndarray]:
        """The link rows, then the stretching rows (those present), stacked: ``(R, 6G)``, ``(R,)``
        read-only C-contiguous float64, ``R = 0`` without any. Built once per set: every feasibility
        test of a call re-uses them (the set is frozen, so the cache cannot go stale)."""
        rows, rhs = [np.zeros((0, 6 * self.num_grippers))], [np.zeros(0)]
        if len(self.link_rhs):
            rows.append(self.link_rows)
            rhs.append(self.link_rhs)
        if self.stretch is not None and len(self.stretch.rhs):
            rows.append(self.stretch.rows)
            rhs.append(self.stretch.rhs)
        return _read_only(np.vstack(rows)), _read_only(np.concatenate(rhs))

    @functools.cached_property
    def _linear(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`linear_rows`, built once per set (read-only arrays)."""
        n = 6 * self.num_grippers
        a = np.zeros((self.num_grippers, n))
        for g in range(self.num_grippers):
            a[g, 6 * g : 6 * g + 3] = self.collision_normal[g]
        rows, rhs = self._extra
        return _read_only(np.vstack([a, rows])), _read_only(np.concatenate([self.collision_rhs, rhs]))

    def linear_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """Every linear row ``A dq >= b`` (read-only ``(R, 6G)``, ``(R,)``): the gripper collision
        rows, the link rows, then the stretching rows."""
        return self._linear

    def packed(self) -> tuple[np.ndarray, ...]:
        """The set's rows as the compiled loops take them (read-only, built once per set): collision
        normals (G, 3) and right-hand sides (G,), the link and stretching rows (R, 6G) and theirs (R,),
        the cones' gripper (C,), motion map (C, 3, 6), axis (C, 3) and cos_half (C,)."""
        return (*self._collision, *self._extra, *self._cone_arrays)

    def admits_no_motion(self, tol: float = 1e-9) -> bool:
        """``feasible(0)`` for a fraction of its cost: no motion meets the step bound and every cone
        (apex at 0), so only the linear rows ``a . dq >= b`` can exclude it (``b <= tol``)."""
        rhs = self._collision[1]
        extra = self._extra[1]
        return float(rhs.max(initial=-np.inf)) <= tol and float(extra.max(initial=-np.inf)) <= tol

    def violation(self, dq: np.ndarray) -> np.ndarray:
        """(2G + G + links + rows + cones,) non-negative violations of every exact constraint (0 =
        satisfied): step norms, rotation bounds, collision rows, link and stretching rows, cones."""
        return np.maximum(self.margins(dq), 0.0)

    def margins(self, dq: np.ndarray) -> np.ndarray:
        """The constraints' signed excesses (> 0: violated), in :meth:`violation`'s order: one
        compiled loop (:func:`controllers.constraint_kernels.constraint_margins`)."""
        c = np.ascontiguousarray(np.asarray(dq, float).reshape(self.num_grippers, 6))
        step = self.step
        return constraint_margins(c, step.d_max, step.rotation_weight**2, step.max_rotation, *self.packed())

    def feasible(self, dq: np.ndarray, tol: float = 1e-9) -> bool:
        """Whether every violation is at most ``tol``. ``max(x, 0) <= tol`` is ``x <= tol`` for ``tol
        >= 0`` and never holds for ``tol < 0`` (a NaN fails both), so the test reads the largest
        margin, without clipping."""
        return tol >= 0.0 and float(self.margins(dq).max()) <= tol

    @functools.cached_property
    def _collision(self) -> tuple[np.ndarray, np.ndarray]:
        """The collision normals and right-hand sides as C-contiguous float64 (the loop's inputs)."""
        return (np.ascontiguousarray(self.collision_normal, float).reshape(self.num_grippers, 3),
                np.ascontiguousarray(self.collision_rhs, float).reshape(self.num_grippers))

    @functools.cached_property
    def _cone_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The cones stacked: gripper (C,), motion map (C, 3, 6), axis (C, 3), cos_half (C,)."""
        ks = self.cones
        return (np.array([k.gripper for k in ks], np.int64),
                np.array([k.motion_map for k in ks], float).reshape(len(ks), 3, 6),
                np.array([k.axis for k in ks], float).reshape(len(ks), 3),
                np.array([k.cos_half for k in ks], float))

    def active(self, dq: np.ndarray, tol: float = 1e-7) -> tuple[str, ...]:
        """Names of the constraints active (tight within ``tol``: margin >= -tol) at ``dq``, in
        :meth:`violation`'s order: ``step{g}``, ``rotation{g}``, ``collision{g}``, ``link{r}``, the
        stretching rows as ``{kind}{r}``, ``cone{g}{k}``."""
        kinds = () if self.stretch is None else self.stretch.kind
        names = _constraint_names(self.num_grippers, len(self.link_rhs), kinds,
                                  tuple((k.gripper, k.other) for k in self.cones))
        return tuple(names[i] for i in np.flatnonzero(self.margins(dq) >= -tol).tolist())

    @classmethod
    def step_only(cls, num_grippers: int, step: StepBound) -> ConstraintSet:
        """The step sets alone (collision rows that always hold: ``0 . dx >= -1 m``)."""
        return cls(num_grippers, step, np.zeros((num_grippers, 3)), np.full(num_grippers, -1.0), (), False)

    def without_cones(self) -> ConstraintSet:
        """The same set with the stretching cones and rows dropped (step bound and collision only)."""
        return self._replace(cones=(), stretch=None)

    def _replace(self, **changes) -> ConstraintSet:
        """``dataclasses.replace(self, **changes)``, keeping the cached arrays that do not depend on
        the changed fields (the relaxations of one state share most of them: measured, rebuilding
        them was 30-50 us of a cloth call that relaxed its set)."""
        out = dataclasses.replace(self, **changes)
        cached = self.__dict__
        keep = {"_collision": ("collision_normal", "collision_rhs"), "_cone_arrays": ("cones",),
                "_extra": ("link_rows", "link_rhs", "stretch"),
                "_linear": ("collision_normal", "collision_rhs", "link_rows", "link_rhs", "stretch")}
        for name, fields in keep.items():
            if name in cached and not any(f in changes for f in fields):
                out.__dict__[name] = cached[name]
        return out

    def relaxations(self):
        """``(status, set)`` from the full set to the safety rows alone, in the order a controller
        falls back when a set is empty: first the stretching rows without the paper's cones (the
        rows measure the stretch the cones only restrict the direction of), then the rows at "no
        predicted growth" (no row asks for shortening), then only the rows that were asking for it
        (at no growth), then the paper's cones alone, then those rows without cones, last step bound
        and collision only. Every set after the second admits ``dq = 0`` unless a collision row
        asks to back off.

        The rows without cones come first because, measured (an unseen cloth carried past two poles,
        seed 1, step 115 on): a gripper within ``l_c`` of a pole had to back off where its cones
        forbade it, the old order fell to "cones relaxed, growing rows at no growth", which pulled
        at the full step (gamma 1.17 -> 1.24), and then to "rows at no growth" with the cones, whose
        only answer was no motion for the last 130 steps with gamma above 1.2. The rows alone were
        feasible at every one of those steps; with them first the run never exceeded 1.18.
        """
        yield "ok", self
        st = self.stretch
        if st is not None and len(st.rhs):
            if self.cones:
                yield "cones relaxed, stretching rows kept", self._replace(cones=())
            yield "stretching rows at no predicted growth", self._replace(
                stretch=dataclasses.replace(st, rhs=np.minimum(st.rhs, 0.0)))
            growing = st.rhs > 0
            only = dataclasses.replace(st, rows=st.rows[growing], rhs=np.zeros(int(growing.sum())),
                                       kind=tuple(k for k, g in zip(st.kind, growing, strict=True) if g),
                                       pairs=None if st.pairs is None else st.pairs[growing])
            if growing.any():
                yield "only the growing stretching rows", self._replace(stretch=only)
            if self.cones:
                yield "stretching rows relaxed", self._replace(stretch=None)
                if growing.any():
                    yield ("cones relaxed, growing stretching rows kept (infeasible with collision and step bound)",
                           self._replace(cones=(), stretch=only))
        yield "cones relaxed (infeasible with collision and step bound)", self.without_cones()

    def polyhedral(self, sides: int = 8, inner: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Polyhedral approximation of the linear and conic rows: ``A dq >= b``.

        The collision rows are exact; each cone becomes the pyramid with ``sides`` faces inscribed
        in it (``inner``: every dq it admits satisfies the exact cone) or circumscribed about it
        (it admits every dq the cone admits). The step bound is not included.
        """
        a_lin, b_lin = self.linear_rows()
        rows, rhs = list(a_lin), list(b_lin)
        for k in self.cones:
            faces = inscribed_pyramid(k.axis, k.cos_half, sides) if inner else \
                circumscribed_pyramid(k.axis, k.cos_half, sides)
            for face in faces:
                row = np.zeros(6 * self.num_grippers)
                row[6 * k.gripper : 6 * k.gripper + 6] = face @ k.motion_map
                rows.append(row)
                rhs.append(0.0)
        return np.array(rows), np.array(rhs)


@functools.lru_cache(maxsize=256)
def _constraint_names(num_g: int, num_l: int, kinds: tuple[str, ...],
                      cones: tuple[tuple[int, int], ...]) -> tuple[str, ...]:
    """The names :meth:`ConstraintSet.active` gives each margin, in :meth:`ConstraintSet.violation`'s
    order, for a set of this structure (a few structures per episode: built once each)."""
    names = [f"{kind}{g}" for kind in ("step", "rotation", "collision") for g in range(num_g)]
    names += [f"link{r}" for r in range(num_l)]
    names += [f"{kind}{r}" for r, kind in enumerate(kinds)]
    names += [f"cone{g}{k}" for g, k in cones]
    return tuple(names)


def _read_only(a: np.ndarray) -> np.ndarray:
    """``a``, made read-only: a cached array is shared by every caller."""
    a.flags.writeable = False
    return a


def _generators(axis: np.ndarray, cos_half: float, sides: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Unit axis ``u``, ``sides`` unit directions ``w`` (sides, 3) around it, and ``sin`` of the
    half-angle: the cone's generators are ``cos_half u + sin_half w``."""
    u = axis / np.linalg.norm(axis)
    a = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(u, a)
    ang = 2 * np.pi * np.arange(sides) / sides
    return u, np.cos(ang)[:, None] * a + np.sin(ang)[:, None] * b, float(np.sqrt(max(1.0 - cos_half**2, 0.0)))


def inscribed_pyramid(axis: np.ndarray, cos_half: float, sides: int) -> np.ndarray:
    """(sides, 3) inward face normals ``f`` of the pyramid inscribed in the cone ``{v: axis.v >=
    cos_half |v|}``: ``f . v >= 0`` for all faces implies ``v`` is in the cone."""
    u, w, sin_half = _generators(axis, cos_half, sides)
    edges = cos_half * u + sin_half * w
    faces = np.cross(edges, np.roll(edges, -1, axis=0))  # edge j x edge j+1 points inward
    return faces / np.linalg.norm(faces, axis=1, keepdims=True)


def circumscribed_pyramid(axis: np.ndarray, cos_half: float, sides: int) -> np.ndarray:
    """(sides, 3) inward normals of the pyramid circumscribed about the cone: its faces are the
    cone's tangent planes along ``sides`` generators, so every ``v`` of the cone has ``f . v >= 0``."""
    u, w, sin_half = _generators(axis, cos_half, sides)
    return sin_half * u - cos_half * w


@functools.lru_cache(maxsize=64)
def _stretch_anchors(scene, every_grasped: bool = False) -> tuple[tuple[int, int, int, int], ...]:
    """Per ordered gripper pair (g, k): (g, k, I_g, next vertex from I_g toward I_k); with
    ``every_grasped`` also (g, k, a, next) for every other vertex ``a`` held by ``g`` whose next
    vertex toward ``I_k`` is not held by ``g`` (the edge of a grasped patch: where a rotation of the
    gripper moves the object too). Static per scene."""
    out = []
    for pair in grasp_pairs(scene):
        # The rest path's next vertex from I_g toward I_k (rope: the neighbour; cloth: along the
        # mesh geodesic).
        out.append((pair.g, pair.k, pair.i_g, pair.next_toward(pair.i_g)))
        if every_grasped:
            held = set(int(h) for h in scene.grasped[pair.g])
            for a_g in sorted(held - {pair.i_g}):
                nxt_a = pair.next_toward(a_g)
                if nxt_a not in held:
                    out.append((pair.g, pair.k, a_g, nxt_a))
    return tuple(out)


def build_constraints(scene, observation: dict, l_c: float, s_s: float,
                      step: StepBound | None = None, stretching: StretchRowParams | None = None,
                      distances=None, pair_offsets: dict | None = None) -> ConstraintSet:
    """The constraints of §5 at ``observation``.

    Args:
        scene: ``env.task.scene``.
        observation: the task observation (points, gripper_pos, gripper_obstacle_distance/normal,
            stretch_ratio).
        l_c: safe gripper-obstacle distance [m]; s_s: cosine of the cone half-angle.
        step: the step bound (default ``scene.step_bound``).
        stretching: parameters of the stretching rows beyond the paper (path and pair rows, cones
            on every grasped point at the edge of a grasp); None: the paper's cone only.
        distances: the state's :class:`~dirigid_suite.geometry.ObstacleDistances` if the caller has
            them (shared, not recomputed).
        pair_offsets: corrections of the pair rows' right-hand sides by their last prediction error
            (:class:`~controllers.pair_observer.PairObserver`), or None.

    When a gripper is already closer than ``l_c``, the collision row asks it to back off by at most
    half a step bound, so that the step bound and the collision rows alone always leave a command
    (the cones may still conflict with them: see :func:`controllers.projection.feasible_set`).
    """
    step = scene.step_bound if step is None else step
    d_max = step.d_max
    points = observation["points"]
    dist = np.asarray(observation["gripper_obstacle_distance"], float)
    normal = np.asarray(observation["gripper_obstacle_normal"], float)
    rhs = np.minimum(l_c - dist, 0.5 * d_max)
    # A gripper touching its obstacle has no defined normal (zero): it may not be asked to back
    # off along it, only to stay feasible at no motion.
    rhs = np.where(vector_norms(normal, axis=1) < 0.5, np.minimum(rhs, 0.0), rhs)
    active = float(observation["stretch_ratio"]) > scene.gamma_s
    pos = observation["gripper_pos"]
    cones, cone_arrays = ((), None)
    if active:
        cones, cone_arrays = _cones(_stretch_anchors(scene, stretching is not None), points, pos, s_s)
    link_rows, link_rhs = _link_rows(observation, scene.num_grippers, l_c)
    stretch = None
    if stretching is not None:
        gamma = float(observation["stretch_ratio"])
        path = path_rows(scene, points, pos, gamma, d_max, stretching)
        if distances is None and scene.obstacles:
            distances = scene.obstacle_set.distances(points)
        distance = None if distances is None else distances.dist
        pair = pair_rows(scene, points, pos, distance, d_max, stretching, pair_offsets,
                         slack=not is_taut(gamma, scene.gamma_s, stretching.path_margin))
        pair_index = np.zeros((0, 2), np.int64) if pair.pairs is None else pair.pairs
        pairs = np.concatenate([np.full((len(path.rhs), 2), -1, np.int64), pair_index])
        stretch = StretchRows(np.concatenate([path.rows, pair.rows]), np.concatenate([path.rhs, pair.rhs]),
                              path.kind + pair.kind, pairs)
    out = ConstraintSet(scene.num_grippers, step, normal, rhs, cones, active, link_rows, link_rhs, stretch)
    if cone_arrays is not None:
        out.__dict__["_cone_arrays"] = cone_arrays  # what ConstraintSet._cone_arrays would stack, already stacked
    return out


def _cones(anchors, points: np.ndarray, pos: np.ndarray, s_s: float) -> tuple[tuple[Cone, ...], tuple]:
    """The stretching cones at ``anchors`` (``_stretch_anchors``' (g, k, I_g, next) tuples) and
    :attr:`ConstraintSet._cone_arrays` of them, built by one compiled loop
    (:func:`controllers.constraint_kernels.cone_arrays`; the cones' attributes are read-only views
    into its arrays): as NumPy calls, 15 us per cone."""
    gripper_of, at, toward = _anchor_index(anchors)
    kept, gripper, motion, axis, origin = cone_arrays(np.ascontiguousarray(points, float),
                                                      np.ascontiguousarray(pos, float), gripper_of, at, toward)
    cos_half = np.full(len(kept), float(s_s))
    for a in (gripper, motion, axis, cos_half, origin):
        a.flags.writeable = False  # shared by the cones and the set's cache
    cones = tuple(Cone(anchors[c][0], anchors[c][1], anchors[c][2], origin[r], axis[r], motion[r], s_s)
                  for r, c in enumerate(kept.tolist()))
    return cones, (gripper, motion, axis, cos_half)


@functools.lru_cache(maxsize=64)
def _anchor_index(anchors: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A,) int64 each: the anchors' grippers, points ``I_g`` and next vertices (static per scene)."""
    return tuple(np.array([a[k] for a in anchors], np.int64).reshape(len(anchors)) for k in (0, 2, 3))


def _link_rows(observation: dict, num_g: int, l_c: float) -> tuple[np.ndarray, np.ndarray]:
    """Arm mode: one collision row per arm link, ``n . (J dq_g) >= min(l_c - l, 0)``.

    ``J`` (3, 6) maps gripper ``g``'s command to the motion of the link's point nearest its obstacle
    (through the arm's inverse kinematics). A link already closer than ``l_c`` may not approach
    further (it is not asked to back off, which the step bound might not allow); dq = 0 is always
    feasible for these rows.
    """
    if "link_obstacle_distance" not in observation:
        return np.zeros((0, 6 * num_g)), np.zeros(0)
    dist = np.asarray(observation["link_obstacle_distance"], float)  # (G, L)
    normal = np.asarray(observation["link_obstacle_normal"], float)  # (G, L, 3)
    jac = np.asarray(observation["link_command_jacobian"], float)  # (G, L, 3, 6)
    num_l = dist.shape[1]
    rows = np.zeros((num_g * num_l, 6 * num_g))
    for g in range(num_g):
        rows[g * num_l : (g + 1) * num_l, 6 * g : 6 * g + 6] = np.einsum("lk,lkj->lj", normal[g], jac[g])
    rhs = np.minimum(l_c - dist, 0.0).ravel()
    return rows, rhs

"""Grasp quantities shared by the deformation models.

Both models look at point ``i`` through ``c(i, g)``, the point held by gripper ``g`` that is closest
to ``i`` in the rest shape. The quantities split in two lifetimes:

- :class:`GraspTopology` depends only on the rest metric and the grasp sets (``c(i, g)``, ``rho_ig``
  and the influence ``theta_ig``). It is static over an episode, so :func:`grasp_topology` caches it
  by the identity of the ``rest_geodesic`` array and the contents of the grasp sets.
- :class:`GraspGeometry` adds what depends on the current state (``d_ig``, ``r_ig``). It is computed
  once per control step and reused for every candidate command a controller evaluates.

Arrays are float64, SI units, world frame. ``P`` points, ``G`` grippers. The topology's arrays are
read-only (every state of a scene shares them); a state's arrays are fresh per state and meant to
be read, not written.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import threading
from collections.abc import Sequence

import numpy as np

from controllers.models.grasp_kernels import grasp_state

# rho_ig at or below this (metres) means point i is held by gripper g: it moves rigidly with it.
RIGID_RHO = 1e-12
# Below this length (metres) a direction is undefined (alpha = 1 then).
DIRECTION_EPS = 1e-9
# The native float64 dtype: an identity test is much cheaper than comparing dtypes.
_F64 = np.dtype(np.float64)

_CACHE_SIZE = 8
_cache: collections.OrderedDict[tuple, tuple[np.ndarray, GraspTopology]] = collections.OrderedDict()
_cache_lock = threading.Lock()
# (rest_geodesic, grasped, topology) of the last lookup whose grasp sets are immutable; see _remember.
_last_hit: tuple = (None, None, None)


def _readonly(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.flags.writeable = False


def check_array(name: str, value, shape: tuple, labels: tuple, copy: bool = False) -> np.ndarray:
    """``value`` as a finite float64 array of ``shape``, else ValueError.

    ``shape`` holds ints or None (any size); ``labels`` names each dimension for the message, e.g.
    ``shape=(40, 3), labels=("P", "3")`` reports "points must have shape (P, 3) = (40, 3)". The message
    is only formatted on failure: this runs on every model call.
    """
    try:
        arr = np.array(value, dtype=np.float64, copy=copy or None)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array of shape {_shape_text(shape, labels)}") from exc
    ok = (
        arr.shape == shape
        if None not in shape
        else (
            arr.ndim == len(shape) and all(s is None or a == s for a, s in zip(arr.shape, shape, strict=True))
        )
    )
    if not ok:
        raise ValueError(f"{name} must have shape {_shape_text(shape, labels)}, got {arr.shape}")
    if not _all_finite(arr):
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def _is_f64(arr: np.ndarray) -> bool:
    """Whether ``arr`` holds native float64 (the dtype singleton first: comparing dtypes costs more)."""
    dtype = arr.dtype
    return dtype is _F64 or dtype == _F64


def construct(cls, **fields):
    """A frozen dataclass ``cls`` from all its ``fields``, without the generated ``__init__``.

    That ``__init__`` sets each field through ``object.__setattr__`` and costs as much as several
    NumPy calls; the states are built on every model call. ``cls`` must not need ``__post_init__``.
    """
    out = object.__new__(cls)
    out.__dict__.update(fields)
    return out


def _all_finite(arr: np.ndarray) -> bool:
    """Whether every entry of ``arr`` is finite.

    A sum of squares is finite only if every entry is, and one dot product costs half of
    ``isfinite(arr).all()`` at these sizes; huge finite entries that overflow it get the exact test.
    """
    flat = arr.reshape(-1)
    return math.isfinite(flat.dot(flat)) or bool(np.isfinite(arr).all())


def _state_arrays(points, gripper_pos, gripper_rot, num_p: int, num_g: int):
    """``points`` ``(P, 3)``, ``gripper_pos`` ``(G, 3)``, ``gripper_rot`` ``(G, 3, 3)`` as C-contiguous
    float64 arrays, else the ValueError of :func:`check_array` that names the first bad one (the
    slow path of :meth:`GraspGeometry.compute`, whose compiled loop then copies them)."""
    shapes = ((num_p, 3), (num_g, 3), (num_g, 3, 3))
    names, labels = ("points", "gripper_pos", "gripper_rot"), (("P", "3"), ("G", "3"), ("G", "3", "3"))
    checked = zip(names, (points, gripper_pos, gripper_rot), shapes, labels, strict=True)
    return tuple(np.ascontiguousarray(check_array(name, a, shape, lab)) for name, a, shape, lab in checked)


def _shape_text(shape: tuple, labels: tuple) -> str:
    sizes = ", ".join("N" if s is None else str(s) for s in shape)
    text = f"({', '.join(labels)}{',' if len(labels) == 1 else ''})"
    return f"{text} = ({sizes}{',' if len(shape) == 1 else ''})"


def check_commands(dqs, num_grippers: int, batch: bool) -> np.ndarray:
    """Validate gripper commands; returns ``(N, G, 6)`` (``N = 1`` when ``batch`` is false).

    A command is ``[dx (3) world displacement [m], dth (3) world rotation vector [rad]]`` per
    gripper, over one control step: ``dq`` is ``(6G,)``, ``dqs`` is ``(N, 6G)``.
    """
    n6 = 6 * num_grippers
    if batch:
        arr = check_array("dqs", dqs, (None, n6), ("N", "6G"))
    else:
        arr = check_array("dq", dqs, (n6,), ("6G",))
    return arr.reshape(-1, num_grippers, 6)


def check_gain(name: str, value) -> float:
    """A model parameter as a finite non-negative float, else ValueError."""
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number, got {value!r}") from exc
    if not np.isfinite(v) or v < 0:
        raise ValueError(f"{name} must be finite and non-negative, got {value!r}")
    return v


def _check_grasped(grasped, num_points: int) -> tuple[np.ndarray, ...]:
    if isinstance(grasped, np.ndarray) and grasped.ndim == 1:
        raise ValueError("grasped must be a sequence of G index arrays, one per gripper, not one array")
    try:
        sets = [np.asarray(g) for g in grasped]
    except TypeError as exc:
        raise ValueError("grasped must be a sequence of G index arrays, one per gripper") from exc
    if not sets:
        raise ValueError("grasped is empty: at least one gripper is needed")
    out = []
    for g, idx in enumerate(sets):
        if idx.ndim != 1 or idx.size == 0:
            raise ValueError(f"grasped[{g}] must be a non-empty 1-D index array, got shape {idx.shape}")
        if not np.issubdtype(idx.dtype, np.integer):
            raise ValueError(f"grasped[{g}] must hold integer vertex indices, got dtype {idx.dtype}")
        if idx.min() < 0 or idx.max() >= num_points:
            raise ValueError(f"grasped[{g}] has an index outside [0, P) = [0, {num_points})")
        idx = idx.astype(np.intp, copy=True)
        _readonly(idx)
        out.append(idx)
    return tuple(out)


def _check_rest_geodesic(rest_geodesic) -> np.ndarray:
    rho = np.asarray(rest_geodesic, dtype=np.float64) if rest_geodesic is not None else None
    if rho is None or rho.ndim != 2 or rho.shape[0] != rho.shape[1] or rho.shape[0] == 0:
        shape = None if rho is None else rho.shape
        raise ValueError(f"rest_geodesic must be a square (P, P) array, got shape {shape}")
    if not np.isfinite(rho).all():
        raise ValueError("rest_geodesic contains NaN or inf (is the mesh connected?)")
    if (rho < 0).any():
        raise ValueError("rest_geodesic has negative distances")
    tol = 1e-9 * max(1.0, float(rho.max()))
    if np.abs(rho - rho.T).max() > tol:
        raise ValueError("rest_geodesic is not symmetric")
    return rho


@dataclasses.dataclass(frozen=True, eq=False)
class GraspTopology:
    """Static grasp quantities of one scene (rest metric + grasp sets); all arrays read-only.

    Attributes:
        grasped: ``G`` index arrays, the vertices held by each gripper.
        closest: ``(P, G)`` int, ``c(i, g) = argmin_{j in A_g} rho[i, j]`` (first in ``A_g`` order on ties).
        rho: ``(P, G)`` [m], ``rho_ig = rho[i, c(i, g)]``.
        rigid: ``(P, G)`` bool, ``rho_ig == 0``: point ``i`` is held by gripper ``g``.
        theta: ``(P, G)``, the influence of gripper ``g`` on point ``i`` (Eq. 8); rows sum to 1. A held
            point belongs wholly to its gripper, split evenly when several grippers hold it.
        inv_rho: ``(P, G)`` [1/m], ``1 / rho_ig``, 0 where ``rigid``.
    """

    grasped: tuple[np.ndarray, ...]
    closest: np.ndarray
    rho: np.ndarray
    rigid: np.ndarray
    theta: np.ndarray
    inv_rho: np.ndarray
    # Static derived arrays (exp(-k rho), ...) memoised by key: rho is static, so they are too.
    _memo: dict = dataclasses.field(default_factory=dict, repr=False)
    # Scatter layouts of rotation_map() and dot_map(), which are rebuilt every state.
    _rot_layout: tuple = dataclasses.field(default=(), repr=False)
    _dot_dst: np.ndarray | None = dataclasses.field(default=None, repr=False)

    def __repr__(self) -> str:
        return f"GraspTopology(P={self.num_points}, G={self.num_grippers})"

    @property
    def num_points(self) -> int:
        return self.closest.shape[0]

    @property
    def num_grippers(self) -> int:
        return self.closest.shape[1]

    @property
    def rigid_f(self) -> np.ndarray:
        """``(P, G)`` float64, 1 where ``rigid`` (arithmetic on floats is faster than on bools)."""
        return self._memoise("rigid_f", lambda: self.rigid.astype(np.float64))

    def scaled_rho(self, k: float) -> np.ndarray:
        """``(P, G)`` ``k * rho_ig`` (memoised per ``k``)."""
        return self._memoise(("scaled_rho", k), lambda: k * self.rho)

    def decay(self, k: float) -> np.ndarray:
        """``(P, G)`` ``exp(-k rho_ig)`` (memoised per ``k``)."""
        return self._memoise(("decay", k), lambda: np.exp(-k * self.rho))

    def theta_decay(self, k: float) -> np.ndarray:
        """``(P, G)`` ``theta_ig * exp(-k rho_ig)`` (memoised per ``k``)."""
        return self._memoise(("theta_decay", k), lambda: self.theta * self.decay(k))

    def _memoise(self, key, make):
        out = self._memo.get(key)
        if out is None:
            out = make()
            for array in out if isinstance(out, tuple) else (out,):
                array.flags.writeable = False
            if len(self._memo) < 32:  # a few models share a scene; do not grow without bound
                self._memo[key] = out
        return out

    def cached(self, key, make):
        """``make(self)``, an array or a tuple of arrays, memoised under ``key`` and made read-only.

        For a model's static per-scene factors (keyed by the model's parameters): one lookup per
        state instead of one per factor.
        """
        out = self._memo.get(key)
        return out if out is not None else self._memoise(key, lambda: make(self))

    @classmethod
    def build(cls, rest_geodesic, grasped: Sequence) -> GraspTopology:
        """Validate ``rest_geodesic`` ``(P, P)`` [m] and ``grasped`` and compute the topology (no cache)."""
        geo = _check_rest_geodesic(rest_geodesic)
        sets = _check_grasped(grasped, geo.shape[0])
        num_p, num_g = geo.shape[0], len(sets)
        closest = np.empty((num_p, num_g), dtype=np.intp)
        for g, idx in enumerate(sets):  # G <= a few grippers
            closest[:, g] = idx[np.argmin(geo[:, idx], axis=1)]
        rho = np.take_along_axis(geo, closest, axis=1)
        rigid = rho <= RIGID_RHO
        rho = np.where(rigid, 0.0, rho)
        inv_rho = np.divide(1.0, rho, out=np.zeros_like(rho), where=~rigid)
        # x_ig = min_k rho_ik / rho_ig normalises to (1/rho_ig) / sum_m (1/rho_im); a held point's
        # limit is an even split among the grippers that hold it.
        held = rigid.any(axis=1, keepdims=True)
        share = np.where(held, rigid.astype(np.float64), inv_rho)
        theta = share / share.sum(axis=1, keepdims=True)
        rot_layout = _rotation_layout(num_p, num_g)
        p, g, k = np.meshgrid(np.arange(num_p), np.arange(num_g), np.arange(3), indexing="ij")
        dot_dst = (((g * 3 + k) * num_p + p) * num_g + g).ravel()
        _readonly(closest, rho, rigid, theta, inv_rho, dot_dst, *rot_layout)
        return cls(sets, closest, rho, rigid, theta, inv_rho, _rot_layout=rot_layout, _dot_dst=dot_dst)


# dth x r = M(r) dth with M = [[0, r_z, -r_y], [-r_z, 0, r_x], [r_y, -r_x, 0]]:
# (row a, column b, component of r, sign) for the six non-zero entries.
_CROSS_ENTRIES = (
    (0, 1, 2, 1.0),
    (0, 2, 1, -1.0),
    (1, 0, 2, -1.0),
    (1, 2, 0, 1.0),
    (2, 0, 1, 1.0),
    (2, 1, 0, -1.0),
)


def _rotation_layout(num_p: int, num_g: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flat sources in ``(P, G, 3)``, targets in ``(P, 3, G, 3)`` and signs of the entries of M(r)."""
    p, g = np.meshgrid(np.arange(num_p), np.arange(num_g), indexing="ij")
    src = np.stack([(p * num_g + g) * 3 + k for _, _, k, _ in _CROSS_ENTRIES], -1).ravel()
    dst = np.stack([((p * 3 + a) * num_g + g) * 3 + b for a, b, _, _ in _CROSS_ENTRIES], -1).ravel()
    sign = np.tile([e[3] for e in _CROSS_ENTRIES], num_p * num_g)
    return src, dst, sign


def grasp_topology(rest_geodesic, grasped: Sequence) -> GraspTopology:
    """:meth:`GraspTopology.build`, cached.

    ``rho`` is static over an episode, so the topology is cached by the *identity* of the
    ``rest_geodesic`` array (the cache keeps a reference, so the identity cannot be recycled) and
    the contents of the grasp sets. ``rest_geodesic`` is therefore treated as immutable: after
    editing it in place, call :func:`clear_topology_cache`. Passing a fresh array (e.g. a list)
    each call is correct but re-validates the ``(P, P)`` matrix every time. Grasp sets passed as the
    same tuple of read-only arrays (``Scene.grasped``) as the last call skip even the lookup.
    """
    last = _last_hit
    if last[1] is grasped and last[0] is rest_geodesic and last[2] is not None:
        return last[2]
    try:
        sets = tuple((a.dtype.str, a.shape, a.tobytes()) for a in map(np.asarray, grasped))
        key = (id(rest_geodesic), sets)
    except TypeError:
        return GraspTopology.build(rest_geodesic, grasped)  # let build() word the error
    with _cache_lock:
        hit = _cache.get(key)
        if hit is not None and hit[0] is rest_geodesic:
            _cache.move_to_end(key)
            _remember(rest_geodesic, grasped, hit[1])
            return hit[1]
    topo = GraspTopology.build(rest_geodesic, grasped)
    if isinstance(rest_geodesic, np.ndarray):
        with _cache_lock:
            _cache[key] = (rest_geodesic, topo)
            while len(_cache) > _CACHE_SIZE:
                _cache.popitem(last=False)
        _remember(rest_geodesic, grasped, topo)
    return topo


def _remember(rest_geodesic, grasped, topo: GraspTopology) -> None:
    """Keep the last hit for the identity fast path of :func:`grasp_topology`.

    Only grasp sets that cannot change behind the cache's back qualify: a tuple (not a list, which
    can be refilled) of read-only arrays that own their data, such as ``Scene.grasped``. Then the same
    objects mean the same contents, and the lookup skips hashing the grasp sets.
    """
    global _last_hit
    if type(grasped) is tuple and all(
        type(a) is np.ndarray and not a.flags.writeable and a.flags.owndata for a in grasped
    ):
        _last_hit = (rest_geodesic, grasped, topo)


def clear_topology_cache() -> None:
    """Forget every cached :class:`GraspTopology` (needed only after mutating a rest metric in place)."""
    global _last_hit
    with _cache_lock:
        _cache.clear()
        _last_hit = (None, None, None)


@dataclasses.dataclass(frozen=True, eq=False)
class GraspGeometry:
    """Grasp quantities of one state, shared by both models and by the controllers.

    Attributes:
        topology: the static :class:`GraspTopology`.
        points: ``(P, 3)`` [m] current positions (a copy).
        gripper_pos: ``(G, 3)`` [m] gripper origins ``x_g``.
        gripper_rot: ``(G, 3, 3)`` gripper rotations ``R_g`` (commands are world-frame, so the models do
            not need them; kept for controllers).
        d: ``(P, G, 3)`` [m], ``d_ig = p_c(i,g) - p_i``.
        d_norm: ``(P, G)`` [m], ``|d_ig|``.
        r: ``(P, G, 3)`` [m], lever arm ``r_ig = p_i - x_g`` (rigid-body, so a held point moves rigidly).
    """

    topology: GraspTopology
    points: np.ndarray
    gripper_pos: np.ndarray
    gripper_rot: np.ndarray
    d: np.ndarray
    d_norm: np.ndarray
    r: np.ndarray

    @classmethod
    def compute(cls, points, rest_geodesic, grasped: Sequence, gripper_pos, gripper_rot) -> GraspGeometry:
        """Validate the inputs and compute the state's quantities (the topology comes from the cache)."""
        topo = grasp_topology(rest_geodesic, grasped)
        num_p, num_g = topo.closest.shape
        # The usual call passes C-contiguous float64 arrays of the right shapes: the compiled loop
        # copies and checks them itself. Anything else is converted (and any error worded) first.
        if not (
            type(points) is np.ndarray and type(gripper_pos) is np.ndarray and type(gripper_rot) is np.ndarray
            and _is_f64(points) and _is_f64(gripper_pos) and _is_f64(gripper_rot)
            and points.shape == (num_p, 3) and gripper_pos.shape == (num_g, 3) and gripper_rot.shape == (num_g, 3, 3)
            and points.flags.c_contiguous and gripper_pos.flags.c_contiguous and gripper_rot.flags.c_contiguous
        ):
            points, gripper_pos, gripper_rot = _state_arrays(points, gripper_pos, gripper_rot, num_p, num_g)
        finite, pts, pos, rot, d, d_norm, r = grasp_state(points, gripper_pos, gripper_rot, topo.closest)
        if not finite:
            _state_arrays(points, gripper_pos, gripper_rot, num_p, num_g)  # raises, naming the array
            raise ValueError("the state contains NaN or inf")
        return construct(cls, topology=topo, points=pts, gripper_pos=pos, gripper_rot=rot, d=d, d_norm=d_norm, r=r)

    def __repr__(self) -> str:
        return f"GraspGeometry(P={self.num_points}, G={self.num_grippers})"

    # Static quantities, forwarded so that a state reads as one object.
    @property
    def closest(self) -> np.ndarray:
        """``(P, G)`` int, ``c(i, g)``."""
        return self.topology.closest

    @property
    def rho(self) -> np.ndarray:
        """``(P, G)`` [m], ``rho_ig``."""
        return self.topology.rho

    @property
    def theta(self) -> np.ndarray:
        """``(P, G)``, influence of gripper ``g`` on point ``i``; rows sum to 1."""
        return self.topology.theta

    @property
    def rigid(self) -> np.ndarray:
        """``(P, G)`` bool, point ``i`` is held by gripper ``g``."""
        return self.topology.rigid

    @property
    def num_points(self) -> int:
        return self.topology.num_points

    @property
    def num_grippers(self) -> int:
        return self.topology.num_grippers

    def rotation_map(self, weight: np.ndarray) -> np.ndarray:
        """``(3P, 3G)`` matrix ``M`` with ``(M @ dth)[3i:3i+3] = sum_g weight_ig * (dth_g x r_ig)``.

        ``dth`` is the stacked ``(3G,)`` world rotation vectors; ``weight`` is ``(P, G)``. This is the
        small-angle rotational Jacobian of the paper (Eq. 6), written for world-frame rotation vectors.
        """
        return self.lever_rotation_map(weight[:, :, None] * self.r)

    def lever_rotation_map(self, lever: np.ndarray) -> np.ndarray:
        """:meth:`rotation_map` from the weighted lever arms ``weight_ig * r_ig`` ``(P, G, 3)`` [m]."""
        num_p, num_g, _ = lever.shape
        src, dst, sign = self.topology._rot_layout
        m = np.zeros(9 * num_p * num_g)
        m[dst] = lever.reshape(-1)[src] * sign
        return m.reshape(3 * num_p, 3 * num_g)

    def dot_map(self, vectors: np.ndarray) -> np.ndarray:
        """``(3G, P*G)`` block matrix ``B`` with ``(dx @ B)[i*G + g] = vectors_ig . dx_g``.

        ``dx`` is the stacked ``(3G,)`` (or ``(N, 3G)``) gripper vectors and ``vectors`` ``(P, G, 3)``:
        one matmul evaluates every per-gripper dot product for a whole batch of commands.
        """
        num_p, num_g, _ = vectors.shape
        m = np.zeros(3 * num_g * num_p * num_g)
        m[self.topology._dot_dst] = vectors.reshape(-1)
        return m.reshape(3 * num_g, num_p * num_g)


class GeometryView:
    """Mixin: a model state's :class:`GraspGeometry`, read through the state itself.

    The subclass has a ``geometry`` attribute; controllers then read one object.
    """

    geometry: GraspGeometry

    @property
    def points(self) -> np.ndarray:
        """``(P, 3)`` [m] current positions."""
        return self.geometry.points

    @property
    def theta(self) -> np.ndarray:
        """``(P, G)`` influence of each gripper; rows sum to 1."""
        return self.geometry.topology.theta

    @property
    def rho(self) -> np.ndarray:
        """``(P, G)`` [m] rest geodesic distance to the closest held point."""
        return self.geometry.topology.rho

    @property
    def closest(self) -> np.ndarray:
        """``(P, G)`` int, index of the closest held point ``c(i, g)``."""
        return self.geometry.topology.closest

    @property
    def d(self) -> np.ndarray:
        """``(P, G, 3)`` [m], ``p_c(i,g) - p_i``."""
        return self.geometry.d

    @property
    def r(self) -> np.ndarray:
        """``(P, G, 3)`` [m], lever arm ``p_i - x_g``."""
        return self.geometry.r

    @property
    def num_points(self) -> int:
        return self.geometry.topology.num_points

    @property
    def num_grippers(self) -> int:
        return self.geometry.topology.num_grippers

    def __repr__(self) -> str:
        return f"{type(self).__name__}(P={self.num_points}, G={self.num_grippers})"

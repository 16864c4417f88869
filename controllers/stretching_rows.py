"""Stretching rows beyond the paper's cone: linear rows ``a . dq >= b`` that give stretch back.

The paper's cone (Eq. 12-13) restricts the direction of the grasped points' motion once gamma
exceeds gamma_s. Measured, that alone never removes stretch (no motion is always allowed, so a
rope wrapped 10% over length stays there) and it switches off whenever gamma dips below gamma_s,
when one full step pulls again. Two always-on kinds of rows fix that:

- **path rows**, one per gripper pair: ``L`` is the current length of the rest shortest path from
  ``I_g`` to ``I_k``. For a taut path, moving its ends changes ``L`` by ``-(u_g . v_g + u_k . v_k)``
  (``u`` the unit tangents at the ends, pointing into the path; ``v`` the ends' motion) whatever is
  wrapped in between. Row: ``u_g . v_g + u_k . v_k >= min(kappa L (gamma_p - gamma_t) / gamma_p,
  cap d_max)`` with ``gamma_t = gamma_s - path_margin``: below ``gamma_t`` the path may lengthen by a
  shrinking allowance, above it must shorten, with no switching. ``gamma_p`` is the path's own
  stretch ``L / L_0``, ``L_0`` its rest length (``path_stretch="path"``, the default) or, as first
  prototyped, the object's gamma (``"object"``). Measured (seeds 0-9, mean final task error, with the reversal
  damping of :mod:`controllers.reversal`): with the object's gamma a cloth stretched at the pole
  made the path row pull the grippers together whatever the path between them did, and the pole
  task ended anywhere in 14-24 (18.0 +- 1.1); with the path's own stretch every seed settles
  where the pole holds the cloth, 18.09 +- 0.10 (seeds 10-19: 18.06 +- 0.13), max gamma
  1.174-1.186 (was 1.167-1.209).
- **pair rows**, on the model-predicted change of ``l = |p_i - p_j|`` for the ``pair_count`` most
  strained point pairs and every structural edge with exactly one end grasped (where the grippers
  stretch the object first): the directional-rigidity model linearised at ``dq = 0`` with
  ``alpha = 1``, and points within ``anchor_distance`` of an obstacle acting as fixed anchors in
  the inverse-geodesic weights, ``theta'_ig = (1/rho_ig) / (sum_h 1/rho_ih + 1/rho_iA)`` (an
  object caught on an obstacle is stretched between the grippers and the contact, which the
  gripper-pair path does not see; this also covers a single gripper). With ``-a . dq`` the
  predicted ``dl`` and ``s = l / rho_ij``: ``a . dq >= min(kappa l (s - gamma_t') / s,
  pair_cap d_max sum_g |a_g|)``, ``gamma_t' = gamma_s - pair_margin``. The end of a pair farther
  from every grasp is taken to follow its modelled motion only by ``pair_follow`` (the object's
  far side lags behind a gripper: friction, mass), so a pair next to a grasp still gets a row;
  except on a rope, for a pair whose both ends lie on the rope between two grippers (on their rest
  path or held by one of them): that path's row already bounds how far a pull along the rope
  lengthens it, and the lag there braked only the zig path's last corrections
  (:attr:`StretchRowParams.pair_follow`). A cloth keeps the lag on every pair (the sheet beside a
  path drags on it), and so does a rope held by one gripper (no path row). While the object is
  slack (gamma at most the path rows' ``gamma_t``) those rope pairs between two grippers get no
  row at all: the path row bounds their pull, and their own rows only braked a slack rope's
  straightening (:attr:`StretchRowParams.slack_rope_pairs`).

Where the rows fall short, measured (``cloth.passing_single_pole``, MuJoCo 4.2.0): gamma is nearly
always reached on an edge next to a grasp (the corner edges 1-2 and 18-19: seed 4 at the defaults,
seed 6 at ``path_margin=0.03``), and that edge's row is always among the rows. Above gamma 1.17 its
row predicted a shortening of 0.8 mm per step on average where the edge lengthened by 0.02 mm: the
edge's length is set by the cloth's tension, and its far end follows the grasp. Over all pair rows
the predicted and the actual change correlate at 0.36-0.41. Also measured and not kept: one more
row per gripper on the most stretched rest path from its grasp to an anchor (the path rows'
formula with the far end fixed). The failing robustness runs on seeds 1, 6 and 8 fell to 0-13
steps above gamma_s + 0.02, but seed 4 rose to 26 at the defaults (from 0).

What the rows cost in task error, measured on ``cloth.covering_two_cylinders`` (seeds 0-19, mean
final error +- standard error): 16.2 +- 2.0 with them, 11.5 +- 1.4 with the paper's cones instead
(reversal damping and trust region kept; max gamma 1.30, up to 47% of a run's steps above gamma_s
+ 0.02), 15.2 +- 2.3 for the paper's controller; and 21.7 (seeds 0-9) with the rows and cones at
gamma_s + 0.05. So it is which motions the rows forbid, not the stretch they allow, that costs cover
(measured with the subproblems solved by Clarabel). On ``rope.matching_zig_path``, with the pair
rows on a slack rope as well, the rows held the rope at most at 1.049-1.069 where the paper's
controller pulls it to 1.08-1.11 (gamma_s 1.1), and the mean final error was 0.053 against 0.044 m
over seeds 0-29 (x1.21): the slack rope's edge rows kept the grippers from the pull along the rope
and they turned at the rotation bound instead. Without those rows while slack (the default),
seeds 0-29: 0.040 against 0.044 m, max gamma 1.076-1.104.

Everything here works on the observation and the static scene. The path and pair rows' arithmetic
runs as loops compiled by Numba (:mod:`controllers.stretching_kernels`), in the order of operations
of the NumPy formulas they replaced, so that every row is the same number bit for bit.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
from scipy.spatial import distance

from controllers import stretching_kernels as kernels
from controllers.motion import vector_norms
from controllers.rest_paths import grasp_pairs

STRETCHING_MODES = ("rows", "cone")
# A pair row corrected by its last prediction error (controllers.pair_observer) asks for at most this
# fraction of the step bound along the row: half a step, so that the correction cannot alone make the
# set empty.
OBSERVE_CAP = 0.5
PATH_STRETCH_MODES = ("path", "object")


def check_path_stretch(value: str) -> str:
    """``value`` if it is one of :data:`PATH_STRETCH_MODES`, else ValueError."""
    if value not in PATH_STRETCH_MODES:
        raise ValueError(f"path_stretch must be one of {PATH_STRETCH_MODES}, got {value!r}")
    return value


@dataclasses.dataclass(frozen=True)
class StretchRowParams:
    """Gains and margins of the stretching rows (module docstring).

    Attributes:
        kappa: fraction of the excess length to give back per step [1].
        path_margin: ``gamma_t = gamma_s - path_margin`` for the path rows.
        path_cap: a path row asks for at most ``path_cap * d_max`` of shortening per step.
        pair_count: the most strained point pairs that get a pair row.
        pair_margin: ``gamma_t' = gamma_s - pair_margin`` for the pair rows (cloth pole task, seeds 2, 4,
            7, steps above gamma_s + 0.02 of 250: 34/29/40 at 0.005, 13/5/8 at 0.012, 8/-/2 at 0.02
            with a higher task error; 0.015 between). A larger margin buys no headroom against one
            seed's excursion (seeds 0-9 on MuJoCo 4.2.0, worst seed's steps above / max gamma / mean
            final error: 0/1.186/18.27 at 0.015, 17/1.202/18.34 at 0.02, 18/1.197/18.24 at 0.025,
            both on seed 2, with every row met: see the module docstring on where the rows fall short).
        pair_cap: a pair row asks for at most ``pair_cap * d_max * sum_g |a_g|``.
        anchor_distance: points nearer than this to an obstacle anchor the model's weights [m].
        pair_follow: in a pair row, the end farther (in rest geodesic) from every grasp moves by this
            fraction of its modelled motion (1: the model as it is). Measured on the cloth pole task
            (seeds 0, 1, 2, 4, 6, rows alone): the most strained pair was a border edge two or three edges from a
            grasp, both ends modelled to move with the gripper, so its row asked for nothing while the
            cloth body lagged behind (friction, the pole) and the edge reached 1.22. Steps above
            gamma_s + 0.02 / mean final error: 1: 13-26 of 250 / 9.3; 0.75: <= 4% / 13.7; 0.5: 0-2% /
            16.1; 0: 0 / 20.4. Measured and not kept (seeds 0-9, with the trust region counting
            only taut rises): on a slack object, a lag ramped from none at a pair's rest length to
            ``pair_follow`` at ``gamma_t'`` took ``rope.matching_zig_path`` from 0.086 to 0.044 m
            (cone-only 0.052), but the unseen one-gripper pole drag (seeds 0-4) from 0.042 to
            0.81 m and the drape on a box from 2.11 to 3.09: the lag had been the one brake on a
            slack object's pull (seed 0 of the drag reached 0.021 m at step 130, then pulled on, up
            to the whole bound and consecutive commands alike, as the rope slid past its targets:
            4.9 m by step 290).
            Kept: no lag on a rope's pairs between two grippers (the module docstring; seeds 0-9,
            mean final error): the zig path 0.086 -> 0.043 m (cone-only 0.052), the rope wrapping
            13.16 -> 13.26 (cone-only 12.95) with max gamma 1.090-1.095 and no step above gamma_s + 0.02,
            the unseen box edge 0.148 -> 0.079 and diagonal drag 0.546 -> 0.589. Late in the zig
            path both controllers turn back at nearly the full step on 73-87% of steps while the
            match error flips between a few values; over the last 200 steps ``dirigid`` averaged
            0.081 m (seeds 0.055-0.116) against the cone-only 0.041 (all 0.040-0.043): its pair rows
            next to the grasps kept the grippers from the pull along the rope that the last targets
            need. Without the lag there it averages 0.065 m (0.041-0.089): better, still above the
            cone-only controller, so the last step's 0.043 is partly where the flipping error lands.
            The same rule on every object with two grippers (the lag ramped from none at a pair's
            rest length to ``pair_follow`` at ``gamma_t'``, seeds 0-4) took the pole's worst seed to
            8.4% of steps above gamma_s + 0.02.
            Also not kept (seeds 0-9): the model as it is (1) on every pair with a grasped end:
            zig path 0.077 m, the pole's max gamma 1.206; the far end held still on an
            over-strained pair (the lag growing from ``pair_follow`` at ``gamma_t'`` to a fixed end
            at gamma_s): the pole's worst seed went from 0 to 9 steps above gamma_s + 0.02 while
            its failing robustness runs barely moved (``pair_margin`` 0.01125, seed 6: 37 -> 34).
        k_D, k_r: the directional-rigidity gains of the linearised model.
        path_stretch: the stretch a path row compares with ``gamma_t``: ``"path"``, the path's own
            ``L / L_0`` (``L_0`` its rest length), or ``"object"``, the object's gamma (module docstring).
        slack_rope_pairs: whether a rope's pairs between two grippers keep their pair rows while
            the object is slack (gamma at most the path rows' ``gamma_t``). Default False: the path
            row between the grippers bounds how far a pull lengthens them, and on a slack rope the
            pair rows of its short edges (an allowance of 0.7 mm per step for a 2 cm edge at
            gamma 1.02) bound the pull the model predicts to stretch them while the rope only
            straightens: measured on ``rope.matching_zig_path`` seed 3, the rows were met at their
            bound on 244 of 550 steps and the grippers turned at the rotation bound on 370 (the
            cone-only controller on 80), circling at an error of 0.07-0.15 m. Off while slack (seeds
            0-9, mean final error): see the README's zig path paragraph. Cloth and a rope held by
            one gripper have no such pairs.
    """

    kappa: float = 0.5
    path_margin: float = 0.04
    path_cap: float = 0.5
    pair_count: int = 4
    pair_margin: float = 0.015
    pair_cap: float = 0.1
    anchor_distance: float = 0.004
    pair_follow: float = 0.5
    k_D: float = 10.0
    k_r: float = 20.0
    path_stretch: str = "path"
    slack_rope_pairs: bool = False

    def __post_init__(self) -> None:
        check_path_stretch(self.path_stretch)


@dataclasses.dataclass(frozen=True)
class StretchRows:
    """The rows ``a . dq >= b`` and what they are: ``kind`` per row ("path" or "pair"), the rhs each
    row asked for (``rhs``; positive: the row demands shortening) and ``pairs`` (R, 2) int, each
    pair row's points ``i < j`` (``-1, -1`` for a path row; None when not recorded)."""

    rows: np.ndarray
    rhs: np.ndarray
    kind: tuple[str, ...]
    pairs: np.ndarray | None = None

    @classmethod
    def empty(cls, num_grippers: int) -> StretchRows:
        return cls(np.zeros((0, 6 * num_grippers)), np.zeros(0), ())


@functools.lru_cache(maxsize=32)
def _topology(scene) -> dict:
    """Static per scene: the rest shortest paths between gripper pairs and their rest lengths, each
    point's nearest grasped vertex and rest geodesic per gripper (and to the nearest grasp of any), the
    structural edges with one end grasped."""
    rho = scene.rest_geodesic
    paths = [(pair.g, pair.k, pair.path()) for pair in grasp_pairs(scene) if pair.g < pair.k]
    # With each path its rest length: the sum of its edges' rest lengths (rho of neighbours).
    paths = [(g, k, p, float(rho[p[:-1], p[1:]].sum())) for g, k, p in paths]
    nearest = np.stack([np.asarray(h)[np.argmin(rho[:, h], axis=1)] for h in scene.grasped], axis=1)  # (P, G)
    rho_g = np.stack([rho[:, h].min(axis=1) for h in scene.grasped], axis=1)  # (P, G)
    grasped = np.zeros(scene.num_points, bool)
    for h in scene.grasped:
        grasped[h] = True
    edges = scene.structural_edges
    one_end = edges[grasped[edges[:, 0]] != grasped[edges[:, 1]]]
    iu = np.triu_indices(scene.num_points, 1)
    ends = np.sort(one_end, axis=1)
    # A rope's points on a path between two grippers or held by one of them: the path's row bounds
    # how far a pull along the rope lengthens a pair of them (pair_rows: no lag).
    spanned = np.zeros(scene.num_points, bool)
    if scene.kind == "rope":
        for g, k, p, _ in paths:
            spanned[p] = spanned[scene.grasped[g]] = spanned[scene.grasped[k]] = True
    return {"paths": paths, "nearest": nearest, "rho_g": rho_g, "rho_near": rho_g.min(axis=1), "grasped": grasped,
            "one_end": one_end, "spanned": spanned,
            "one_end_keys": np.unique(ends[:, 0] * scene.num_points + ends[:, 1]), "free": ~grasped,
            "pair_keys": iu[0] * scene.num_points + iu[1],
            "inv_rho": 1.0 / distance.squareform(rho, checks=False)}


def path_rows(scene, points: np.ndarray, gripper_pos: np.ndarray, gamma: float, d_max: float,
              params: StretchRowParams) -> StretchRows:
    """One path row per gripper pair (empty with one gripper); ``gamma`` is the object's, used
    with ``params.path_stretch == "object"``. Computed by
    :func:`controllers.stretching_kernels.path_row`."""
    top = _topology(scene)
    points, gripper_pos = np.asarray(points, float), np.asarray(gripper_pos, float)
    gamma_t = scene.gamma_s - params.path_margin
    own, cap = params.path_stretch == "path", params.path_cap * d_max
    rows, rhs = [], []
    for g, k, path, rest_length in top["paths"]:
        ok, row, value = kernels.path_row(points, gripper_pos, path, g, k, rest_length, own, float(gamma),
                                          params.kappa, gamma_t, cap)
        if ok:
            rows.append(row)
            rhs.append(value)
    if not rows:
        return StretchRows.empty(scene.num_grippers)
    return StretchRows(np.array(rows), np.array(rhs), ("path",) * len(rows))


def linear_motion(scene, points: np.ndarray, gripper_pos: np.ndarray, anchors: np.ndarray,
                  params: StretchRowParams, which: np.ndarray) -> np.ndarray:
    """(len(which), 3, 6G): the linearised model's ``dp_i = D_i dq`` for the points ``which``.

    Directional rigidity at ``dq = 0`` with ``alpha = 1``; ``anchors`` (P,) bool marks points that
    stay where they are and weigh as one more, fixed, "gripper" in the inverse-geodesic weights.
    """
    static = _motion_static(scene, params.k_r)
    num_g = scene.num_grippers
    anchored = np.flatnonzero(anchors)
    if anchored.size:
        theta = _anchored_theta(scene, static, which, anchors, anchored)
    else:  # no anchor: the weights are the scene's (inv_a = 0 adds nothing)
        theta = static["theta"][which]
    at = points[which]
    d = vector_norms(points[static["nearest"][which]] - at[:, None, :], axis=2)  # (W, G)
    beta = np.minimum(1.0, d / static["safe_rho"][which]) ** params.k_D
    beta[static["held"][which]] = 1.0
    lever = at[:, None, :] - gripper_pos[None]  # (W, G, 3)
    lever *= (theta * static["w_r"][which])[..., None]  # scaled by the rotation weight
    x, y, z = lever[..., 0], lever[..., 1], lever[..., 2]
    trans = theta * beta  # (W, G)
    # dth x r = -[r]x dth: rows of -skew(r); one scatter of every non-zero entry (_motion_layout).
    out = np.zeros((len(which), 18 * num_g))
    out[:, _motion_layout(num_g)] = np.concatenate([trans, trans, trans, z, -y, -z, x, y, -x], axis=1)
    return out.reshape(len(which), 3, 6 * num_g)


@functools.lru_cache(maxsize=32)
def _motion_static(scene, k_r: float) -> dict:
    """The command- and state-independent parts of :func:`linear_motion`, per point (P, G), from the
    rest geodesic ``rho_g`` [m] to each gripper's grasp: ``held``, the inverse-geodesic weights ``inv``
    [1/m] and their sum over grippers ``inv_sum`` (P,), and, without anchors, ``theta``; the rotation
    weight ``w_r = exp(-k_r rho_g)``; ``safe_rho`` [m] (1 where held) and each gripper's nearest
    grasped vertex; ``any_held`` (P,) and ``held_theta``, a grasped point's weights (wholly its
    gripper's). Element-wise (or row-wise) the same operations as on a subset of the points, so
    indexing them gives the same numbers bit for bit."""
    top = _topology(scene)
    rho_g = top["rho_g"]
    held = rho_g <= 0.0
    safe_rho = np.where(held, 1.0, rho_g)
    inv = np.where(held, 0.0, 1.0 / safe_rho)
    # A point held by every gripper has no inverse weight at all: 0/0, set to 0 (then held wholly).
    with np.errstate(divide="ignore", invalid="ignore"):
        theta = inv / inv.sum(axis=1)[:, None]
    theta[~np.isfinite(theta)] = 0.0
    _hold_wholly(theta, held)
    held_theta = np.zeros(held.shape)
    any_held = _hold_wholly(held_theta, held)
    return {"held": held, "safe_rho": safe_rho, "inv": inv, "inv_sum": inv.sum(axis=1), "theta": theta,
            "w_r": np.exp(-k_r * rho_g), "nearest": top["nearest"], "any_held": any_held,
            "held_theta": held_theta}


def _hold_wholly(theta: np.ndarray, held: np.ndarray) -> np.ndarray:
    """``theta`` (W, G) in place: a grasped point belongs wholly to its gripper(s)."""
    any_held = held.any(axis=1)
    theta[any_held] = held[any_held] / held[any_held].sum(axis=1, keepdims=True)
    return any_held


def _anchored_theta(scene, static: dict, which: np.ndarray, anchors: np.ndarray, anchored: np.ndarray) -> np.ndarray:
    """(W, G) inverse-geodesic weights of the points ``which`` with the ``anchored`` points (indices,
    non-empty) as one more, fixed, "gripper": anchors (not grasped) do not move."""
    rho_a = np.minimum.reduce(scene.rest_geodesic[which][:, anchored], axis=1)
    with np.errstate(divide="ignore"):
        inv_a = 1.0 / rho_a  # inf where the point is an anchor itself (rho 0)
    theta = static["inv"][which] / (static["inv_sum"][which] + inv_a)[:, None]
    theta[~np.isfinite(theta)] = 0.0
    # Grasped points wholly their gripper's; other anchors do not move.
    any_held = static["any_held"][which]
    theta[anchors[which]] = 0.0
    theta[any_held] = static["held_theta"][which[any_held]]
    return theta


@functools.lru_cache(maxsize=8)
def _motion_layout(num_g: int) -> np.ndarray:
    """(9G,) flat positions in a (3, G, 6) block of :func:`linear_motion`'s non-zero entries, in the
    order of its values: the translation diagonal (k, g, k) for k = 0, 1, 2, then the rotation part
    (0, g, 4), (0, g, 5), (1, g, 3), (1, g, 5), (2, g, 3), (2, g, 4)."""
    entries = ((0, 0), (1, 1), (2, 2), (0, 4), (0, 5), (1, 3), (1, 5), (2, 3), (2, 4))
    g = np.arange(num_g)
    return np.concatenate([k * 6 * num_g + 6 * g + col for k, col in entries])


def strained_pairs(scene, points: np.ndarray, count: int) -> np.ndarray:
    """(<= count + E1, 2) point pairs ``i < j``, in order: the ``count`` most strained (by ``|p_i - p_j|
    / rho_ij``) and the structural edges with exactly one end grasped."""
    top = _topology(scene)
    keys = top["one_end_keys"]
    if count <= 0:
        return kernels.merged_pairs(keys, keys[:0], scene.num_points)
    inv_rho = top["inv_rho"]
    if count < len(inv_rho):
        strain, most, unique = kernels.strain_top(np.ascontiguousarray(np.transpose(points), float), inv_rho, count)
        if not unique:  # a tie at the cut (or a NaN): the set argpartition picks, as before
            most = _most_strained(strain, count)
    else:
        most = np.arange(len(inv_rho))
    return kernels.merged_pairs(keys, top["pair_keys"][most], scene.num_points)


# Below this many pairs a partial sort of all of them is as cheap as the threshold of _most_strained.
_SAMPLED_TOP_MIN = 2048
# Every _SAMPLE_STRIDE-th strain sets _most_strained's threshold; at most _SAMPLED_TOP_MAX pairs may
# pass it (else the full partial sort runs).
_SAMPLE_STRIDE = 64
_SAMPLED_TOP_MAX = 512


def _most_strained(strain: np.ndarray, count: int) -> np.ndarray:
    """Indices (count,) of the ``count`` largest of ``strain`` (L,), the set that
    ``np.argpartition(strain, L - count)[-count:]`` gives (in another order: callers sort them).

    With many pairs (a cloth: 40 000) a threshold from a sample, below the sample's ``count + 1``-th
    largest and so below the whole array's, leaves a few candidates to sort instead of partitioning
    everything. When the ``count``-th and ``count + 1``-th largest are equal (a tie at the cut) or
    a strain is NaN, the set depends on how argpartition breaks the tie: it runs itself then.
    """
    n = len(strain)
    if count >= n:
        return np.arange(n)
    if n >= _SAMPLED_TOP_MIN:
        sample = strain[::_SAMPLE_STRIDE]
        if len(sample) > count and not np.isnan(strain.max()):
            cut = np.partition(sample, len(sample) - count - 1)[len(sample) - count - 1]
            candidates = np.flatnonzero(strain >= cut)  # holds the count + 1 largest at least
            if len(candidates) <= _SAMPLED_TOP_MAX:
                order = np.argsort(strain[candidates])
                values = strain[candidates[order[-count - 1 :]]]
                if values[0] < values[1]:  # sorted: no tie at the cut, so the set is unique
                    return candidates[order[-count:]]
    return np.argpartition(strain, n - count)[-count:]


def pair_rows(scene, points: np.ndarray, gripper_pos: np.ndarray, obstacle_distance: np.ndarray | None,
              d_max: float, params: StretchRowParams, offsets: dict | None = None, slack: bool = False) -> StretchRows:
    """Pair rows on the model-predicted change of the most strained pair lengths (module docstring).

    ``obstacle_distance``: (P,) signed distance of every point to the nearest (inflated) obstacle
    [m], or None without obstacles. ``offsets``: ``{i P + j: correction [m]}``
    (:meth:`controllers.pair_observer.PairObserver.offsets`), added to those pairs' right-hand
    sides, up to ``OBSERVE_CAP * d_max * sum_g |a_g|``. ``slack``: the object is slack (gamma at
    most the path rows' ``gamma_t``): then a rope's pairs between two grippers get no row unless
    ``params.slack_rope_pairs`` (the path row between the grippers bounds their pull; see
    :class:`StretchRowParams`).

    With ``D_i`` the linearised model's motion of point ``i`` (:func:`linear_motion`, the anchors
    those nearer than ``anchor_distance`` to an obstacle and not grasped), ``e`` the unit vector from
    ``p_i`` to ``p_j`` and ``l`` its length: the predicted ``dl = e . (w_j D_j - w_i D_i) dq = -a . dq``,
    where the end farther from every grasp lags (``w = pair_follow``: friction, mass) and the other
    follows the model (``w = 1``). Computed in one call by
    :func:`controllers.stretching_kernels.pair_rows_all` (its parts, step by step, where the strain
    cut is a tie: :func:`_pair_rows_numpy`).
    """
    top = _topology(scene)
    points = np.asarray(points, float)
    static = _motion_static(scene, params.k_r)
    keys = np.array(sorted(offsets), np.int64) if offsets else _NO_KEYS
    values = np.array([offsets[k] for k in keys.tolist()], float) if offsets else _NO_VALUES
    has_distance = obstacle_distance is not None
    status, rows, rhs, pairs = kernels.pair_rows_all(
        np.ascontiguousarray(points), np.ascontiguousarray(gripper_pos, float), int(params.pair_count),
        top["inv_rho"], top["one_end_keys"], top["pair_keys"],
        np.ascontiguousarray(obstacle_distance, float) if has_distance else _NO_VALUES, has_distance,
        params.anchor_distance, top["free"], scene.rest_geodesic, static["held"], static["safe_rho"], static["inv"],
        static["inv_sum"], static["theta"], static["w_r"], static["nearest"], static["any_held"],
        static["held_theta"], top["rho_near"], top["spanned"], params.k_D, params.pair_follow, params.kappa,
        scene.gamma_s - params.pair_margin, params.pair_cap * d_max, keys, values, OBSERVE_CAP * d_max,
        slack and not params.slack_rope_pairs)
    if status == kernels.PAIRS_OK:
        return StretchRows(rows, rhs, ("pair",) * len(rhs), pairs)
    if status == kernels.PAIRS_NONE:
        return StretchRows.empty(scene.num_grippers)
    return _pair_rows_numpy(scene, points, gripper_pos, obstacle_distance, d_max, params, offsets, slack)


_NO_KEYS, _NO_VALUES = np.zeros(0, np.int64), np.zeros(0)


def is_taut(gamma: float, gamma_s: float, path_margin: float) -> bool:
    """Whether an object at stretch ``gamma`` is taut: over the path rows' ``gamma_t = gamma_s -
    path_margin``. Below it a rope between two grippers keeps only its path row
    (:func:`pair_rows`' ``slack``), and the controllers' damping, trust region and observer rest."""
    return gamma > gamma_s - path_margin


def _pair_rows_numpy(scene, points: np.ndarray, gripper_pos: np.ndarray, obstacle_distance: np.ndarray | None,
                     d_max: float, params: StretchRowParams, offsets: dict | None = None,
                     slack: bool = False) -> StretchRows:
    """:func:`pair_rows` step by step (a tie at the strain cut: ``np.argpartition`` picks the pairs)."""
    top = _topology(scene)
    pairs = strained_pairs(scene, points, params.pair_count)
    if len(pairs) == 0:
        return StretchRows.empty(scene.num_grippers)
    if obstacle_distance is None:
        anchors = np.zeros(scene.num_points, bool)
    else:
        anchors = (obstacle_distance < params.anchor_distance) & top["free"]
    static = _motion_static(scene, params.k_r)
    rows, rhs, block = kernels.pair_row_values(
        points, np.asarray(gripper_pos, float), pairs, anchors, np.flatnonzero(anchors), scene.rest_geodesic,
        static["held"],
        static["safe_rho"], static["inv"], static["inv_sum"], static["theta"], static["w_r"], static["nearest"],
        static["any_held"], static["held_theta"], top["rho_near"], top["spanned"], params.k_D, params.pair_follow,
        params.kappa,
        scene.gamma_s - params.pair_margin, params.pair_cap * d_max)
    if offsets:
        # On Python floats: the same numbers as on NumPy's scalars, without their per-operation cost.
        n, cap = scene.num_points, OBSERVE_CAP * d_max
        values, blocks = rhs.tolist(), block.tolist()
        for r, (i, j) in enumerate(pairs.tolist()):
            off = offsets.get(i * n + j)
            if off:
                values[r] = max(values[r], min(values[r] + off, cap * blocks[r]))
        rhs = np.array(values)
    # A pair the grippers cannot change (both ends held by one gripper, or both anchored) gets no row.
    keep = block > 1e-9
    if slack and not params.slack_rope_pairs:
        keep &= ~(top["spanned"][pairs[:, 0]] & top["spanned"][pairs[:, 1]])
    if not keep.all():
        rows, rhs, pairs = rows[keep], rhs[keep], pairs[keep]
    return StretchRows(rows, rhs, ("pair",) * len(rhs), pairs)

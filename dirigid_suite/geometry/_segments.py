"""Entry of segments into one kind of primitive, in the obstacle frame.

Helpers of :mod:`dirigid_suite.geometry`: closed-form intersections with a shape bounding the
inflated obstacle, closed-form guesses of the rounded part met, and the Newton refinement onto the
exact surface, which relies on the convexity facts stated there.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

# A kind's signed distance at local points: (p (3, M), size (S, M)) -> (dist (M,), unit normal (3, M)).
LocalDistance = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


__all__ = ["BOUND", "GRAZING_TOL", "GUESS", "columns", "newton_entry"]

# An entry point is accepted once it lies this close to the surface (m): far below the 1e-9 m asked
# of the queries, above the float64 rounding of coordinates of order 1 m, and below the offsets by
# which callers lift a point off a surface it touches (1e-10 m) so that it does not count as inside.
_SURFACE_TOL = 1e-12
# Newton converges quadratically at a transversal entry and linearly (the distance falls fourfold per
# step) at an exact tangency, so this cap is not reached in practice; it only bounds the loop.
_MAX_NEWTON = 64
# Accepted at the last iteration (grazing contacts); still far below any physical scale.
GRAZING_TOL = 1e-9


# ----------------------------------------------------------------------------------------------------
# Exact intersection of segments with a shape that contains the inflated obstacle, obstacle frame.
# o, d (3, M): segment starts (outside the inflated obstacle) and displacements; size (S, M); r: the
# inflation (m). Returns t (M,): the first parameter in [0, 1] at which o + t d is in the bounding
# shape, inf if none. For halfspaces, spheres, capsules and uninflated boxes and cylinders the bounding
# shape is the inflated obstacle itself, so t is its entry; for rounded boxes and cylinders it is the
# box (cylinder) grown by r across every face, a lower bound of the entry that Newton's method then
# carries to the rounded surface.
#
# These run under np.errstate(divide="ignore", invalid="ignore"): an empty interval shows up as NaN
# (no real root, 0/0 for a segment lying in a face plane), and every comparison with NaN is False, so
# it reads as "not entered" without a guard per division.


def _enter(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """First t in [0, 1] of the interval [lo, hi] of a convex set along a segment, inf if none."""
    t = np.maximum(lo, 0.0)
    return np.where((t <= hi) & (t <= 1.0), t, np.inf)


def _ball_interval(o: np.ndarray, d: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval where |o + t d| <= radius (rows of o, d are the coordinates: 3 for a ball, 2 for an
    infinite cylinder along z); NaN when the line misses.

    The roots of a t^2 + 2 b t + c are taken as q / a and c / q with q = -b - sign(b) sqrt(b^2 - ac),
    which avoids the cancellation of the textbook formula when the start lies close to the surface.
    """
    a = (d * d).sum(axis=0)
    b = (o * d).sum(axis=0)
    c = (o * o).sum(axis=0) - radius * radius
    q = -b - np.copysign(np.sqrt(b * b - a * c), b)
    t1, t2 = q / a, c / q
    return np.minimum(t1, t2), np.maximum(t1, t2)


def _disc_interval(o: np.ndarray, d: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval inside the infinite cylinder x^2 + y^2 <= radius^2."""
    lo, hi = _ball_interval(o[:2], d[:2], radius)
    # A segment parallel to the axis stays inside throughout or never.
    along = (d[0] == 0.0) & (d[1] == 0.0)
    if along.any():
        within = o[0] * o[0] + o[1] * o[1] <= radius * radius
        lo = np.where(along, np.where(within, -np.inf, np.nan), lo)
        hi = np.where(along, np.inf, hi)
    return lo, hi


def _slab_interval(o: np.ndarray, d: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval where |o_k + t d_k| <= half_k for every row k of o, d (K, M); half (K, M)."""
    # d_k = 0 gives -inf/+inf inside the slab, a same-signed pair outside: both read right below.
    t1 = (-half - o) / d
    t2 = (half - o) / d
    return np.minimum(t1, t2).max(axis=0), np.maximum(t1, t2).min(axis=0)


def _bound_halfspace(o: np.ndarray, d: np.ndarray, size: np.ndarray, r: float) -> np.ndarray:
    del size
    t = (r - o[2]) / d[2]  # starts are above the plane z = r; only a downward segment reaches it
    return np.where((d[2] < 0.0) & (t <= 1.0), np.maximum(t, 0.0), np.inf)


def _bound_sphere(o: np.ndarray, d: np.ndarray, size: np.ndarray, r: float) -> np.ndarray:
    return _enter(*_ball_interval(o, d, size[0] + r))


def _bound_capsule(o: np.ndarray, d: np.ndarray, size: np.ndarray, r: float) -> np.ndarray:
    # The capsule is the union of a finite cylinder and two end balls; its entry is the earliest
    # entry into one of the three convex pieces.
    radius, half = size[0] + r, size[1]
    side_lo, side_hi = _disc_interval(o, d, radius)
    axial_lo, axial_hi = _slab_interval(o[2:], d[2:], half[None])
    t = _enter(np.maximum(side_lo, axial_lo), np.minimum(side_hi, axial_hi))
    for sign in (-1.0, 1.0):
        centre = np.zeros_like(o)
        centre[2] = sign * half
        t = np.minimum(t, _enter(*_ball_interval(o - centre, d, radius)))
    return t


def _bound_cylinder(o: np.ndarray, d: np.ndarray, size: np.ndarray, r: float) -> np.ndarray:
    side_lo, side_hi = _disc_interval(o, d, size[0] + r)
    axial_lo, axial_hi = _slab_interval(o[2:], d[2:], size[1:] + r)
    return _enter(np.maximum(side_lo, axial_lo), np.minimum(side_hi, axial_hi))


def _bound_box(o: np.ndarray, d: np.ndarray, size: np.ndarray, r: float) -> np.ndarray:
    return _enter(*_slab_interval(o, d, size + r))


# Rounded boxes: a start for Newton's method from the entry t of the grown shape, nearer to the entry
# than t and most often on it. o, d (3, M), size (S, M), r > 0, t (M,) -> (M,); the caller verifies it.


def _guess_box(o: np.ndarray, d: np.ndarray, size: np.ndarray, r: float, t: np.ndarray) -> np.ndarray:
    """The rounded box is the union of the box grown across each pair of faces, the cylinders of
    radius r round its edges and the balls round its corners. Guess the piece from where the grown box
    is entered (past the box along one axis: a face; two: an edge; three: a corner) and intersect it:
    the entry into the coordinates past the box, as a ball of radius r in those coordinates only."""
    p = o + t * d
    past = np.abs(p) > size
    nearest = np.clip(p, -size, size)  # on the face, edge or corner beside p
    guess = _enter(*_ball_interval((o - nearest) * past, d * past, r))
    return np.where(guess <= 1.0, guess, t)


# The rim of a rounded cylinder is a torus, with no such closed form; Newton's method reaches it from
# the grown cylinder's entry in a few steps.
GUESS = {"box": _guess_box}

BOUND = {
    "halfspace": _bound_halfspace,
    "sphere": _bound_sphere,
    "capsule": _bound_capsule,
    "cylinder": _bound_cylinder,
    "box": _bound_box,
}


def columns(size: np.ndarray, index: np.ndarray) -> np.ndarray:
    """The columns ``index`` of a size array; a (S, 1) one is shared by every column."""
    return size if size.shape[1] == 1 else size[:, index]


def newton_entry(
    distance: LocalDistance,
    o: np.ndarray,
    d: np.ndarray,
    size: np.ndarray,
    t: np.ndarray,
    guess: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Entry of segments o + t d (t in [0, 1]) into a convex body, from lower bounds t (M,) of it.

    ``distance(p, size)`` maps (3, M) points to (signed distance (M,), unit gradient (3, M)).
    Newton's method on f(t) = distance(o + t d) moves monotonically toward the entry from outside
    because f is convex; it stops when the point is within _SURFACE_TOL of the surface, and declares
    a miss when the slope is not negative (f cannot fall any more) or the next iterate passes t = 1.
    Where the starting t is already on the surface (flat, cylindrical and spherical parts, intersected
    exactly) the first evaluation confirms it. ``guess`` (M,), if given, is a likelier entry tried
    first; where it is not on the surface the iteration starts from t, or from the Newton step back
    from the guess when that is inside (both lower bounds: take the later). Returns (t (M,), inf where
    the segment does not enter; outward normal at the entry (3, M), zero where it does not).
    """
    lam = np.full(t.shape, np.inf)
    normal = np.zeros_like(o)
    rows = np.arange(t.size)  # which of the segments o, d, size and t still hold
    if guess is not None:
        f, n = distance(o + guess * d, size)
        done = np.abs(f) <= _SURFACE_TOL
        lam[done], normal[:, done] = guess[done], n[:, done]
        slope = (n * d).sum(axis=0)
        back = guess - f / slope
        # A Newton step is a lower bound from inside, and from outside when the guess fell back to t.
        t = np.where((slope < 0.0) & ((f < 0.0) | (guess <= t)), np.maximum(back, t), t)
        keep = ~done
        if not keep.any():
            return lam, normal
        rows, o, d, size, t = rows[keep], o[:, keep], d[:, keep], columns(size, keep), t[keep]
    for it in range(_MAX_NEWTON):
        f, n = distance(o + t * d, size)
        done = np.abs(f) <= (_SURFACE_TOL if it < _MAX_NEWTON - 1 else GRAZING_TOL)
        if done.any():
            lam[rows[done]] = t[done]
            normal[:, rows[done]] = n[:, done]
            if done.all():
                break
        slope = (n * d).sum(axis=0)
        step = t - f / slope
        # Inside (only through rounding of the starting bound) a Newton step lands outside and
        # before the entry as well; if the slope gives no direction there, back off halfway.
        inside = f < 0.0
        step = np.where(inside & ~(slope < 0.0), 0.5 * t, step)
        keep = ~done & (inside | ((slope < 0.0) & (step <= 1.0)))
        if not keep.all():
            if not keep.any():
                break
            rows, o, d, size, step = rows[keep], o[:, keep], d[:, keep], columns(size, keep), step[keep]
        t = np.maximum(step, 0.0)
    return lam, normal

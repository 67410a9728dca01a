"""The skinned figure's LINEAR keys: the fewest of its baked frames that reproduce the per-frame pose.

>>> import numpy as np
>>> from penwalk.export.figure_keys import Group, fewest_frames, group_error
>>> t = np.arange(31) / 30.0                                       # a second at 30 fps
>>> turn = np.array([0 * t, 0 * t, np.sin(0.5 * t), np.cos(0.5 * t)])  # 57 degrees about z: keys <= 10 apart
>>> spine = Group("spine", (0,), (np.zeros(3),), (np.zeros((3, 0)),), 1e-3)   # its angle only, no points
>>> fewest_frames(t, group_error(spine, {0: turn}, np.zeros((3, 0, 31)), max_turn_deg=10.0)).tolist()
[0, 3, 7, 11, 15, 18, 22, 26, 30]

What is checked at every frame (each joint within 0.5 degree, the feet within 1 mm by forward
kinematics, as Blender plays LINEAR quaternions) and why: docs/keyframes.md, "The figure's keys".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Final, NamedTuple

import numpy as np

from . import skeleton as sk

ANGLE_TOLERANCE_DEG: Final = 0.45
"""The most a joint's interpolated rotation strays from its baked one: issue 22's 0.5 degree, a tenth to spare."""
POSITION_TOLERANCE_M: Final = 0.9e-3
"""The most a leg's joint or a foot's point strays: issue 22's 1 mm, a tenth to spare (the root's and the leg's)."""
BLOCK_FRAMES: Final = 1 << 13
"""Frames fitted at once (a key forced at each block's start): memory, not results."""
# Frames whose error is evaluated at once (``fewest_frames``): memory, not results.
_CHUNK: Final = 1 << 12
TRUNK: Final = ("spine", "chest", "neck", "head")
"""Joints keyed together (one time line): each turns with the swing phase alone, so they need the same frames."""
SHORT_RUN: Final = 4
"""Runs of frames their neighbours' chords hold shorter than this are halved at once (``fewest_frames``): speed."""
MOST_KEYED: Final = ("root", "left leg", "right leg")
"""Groups keying most frames anyway (a leg's swing, the hips' sway): their runs halved, never subdivided (speed)."""
# A failing segment's sides are cut in this share of the pieces a smooth curve would need (fewer
# keys than all of them, a pass more), at most ``_MOST_PIECES``: speed (docs/keyframes.md).
_PIECES = 0.8
_MOST_PIECES = 64
# Frames of a long segment checked first (``fewest_frames``): speed (a segment failing at one
# of them is split there, not at its worst frame).
_SAMPLES: Final = 16
# A failing segment is split at its worst frame, but never within this share of its length of its
# ends: each split shrinks a segment by a fixed factor, so a kink costs O(log n) passes.
_EDGE: Final = 0.1


class Group(NamedTuple):
    """Channels keyed at the same frames, and the points whose positions they must keep.

    Attributes:
        name: what ``asset.extras.penwalk.rig.keys`` and the tests call it.
        joints: the rotation channels, a chain: each joint the parent of the next.
        offsets: (3,) per joint, its rest offset in its parent's frame (the first: in the
            group's frame of reference, the chain's parent's), the file's axes.
        points: (3, P) per joint, the points it carries in its own frame (the heads of the
            bones below it, a foot's ball, toe tip and heel), checked in the frame of reference.
        tolerance_m: how far those points may stray: the groups along any path from the root
            to a point add up to ``POSITION_TOLERANCE_M``.
        translation: the root's group (its translation too; frame of reference: the world;
            its points the hip joints' and the legs', posed as baked).
    """

    name: str
    joints: tuple[int, ...]
    offsets: tuple[np.ndarray, ...]
    points: tuple[np.ndarray, ...]
    tolerance_m: float
    translation: bool = False


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors ``v`` (3, P, m) turned by unit quaternions ``q`` (4, m) (x, y, z, w), component-major.

    Through each quaternion's rotation matrix (Shoemake, "Animating rotation with quaternion
    curves", SIGGRAPH 1985): 9 products per point once the matrix is made, fewer than the
    quaternion sandwich's 18 when a frame turns several points.
    """
    x, y, z, w = q
    xx, yy, zz, xy, xz, yz, wx, wy, wz = x * x, y * y, z * z, x * y, x * z, y * z, w * x, w * y, w * z
    matrix = ((1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)),
              (2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)),
              (2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)))  # fmt: skip
    vx, vy, vz = v
    out = np.empty(np.broadcast_shapes((3, *vx.shape), (3, *x.shape)))
    for row, (a, b, c) in zip(out, matrix, strict=True):  # a vx + b vy + c vz, summed in place (one temporary)
        np.multiply(a, vx, out=row)
        row += b * vy
        row += c * vz
    return out


def chain_points(offsets: Sequence[np.ndarray], quats: Sequence[np.ndarray], points: Sequence[np.ndarray]
                 ) -> np.ndarray:  # fmt: skip
    """The chain's points (3, P, m) in its frame of reference (glTF nodes): ``o_0 + R_0 (p_0, o_1 + R_1 (...))``.

    ``quats``: each joint's (4, m); ``points``: each joint's (3, P_k) in its own frame.
    """
    m = quats[0].shape[1]
    p: np.ndarray = np.zeros((3, 0, m))
    if not any(own.shape[1] for own in points):  # no points (the trunk, an arm): nothing to turn
        return p
    for offset, q, own in zip(reversed(offsets), reversed(quats), reversed(points), strict=True):
        here = np.broadcast_to(own[:, :, None], (3, own.shape[1], m))
        p = rotate(q[:, None, :], np.concatenate([here, p], axis=1)) + offset[:, None, None]
    return p


def _levers(group: Group) -> list[float]:
    """Per joint, the farthest the group's points can be from it: its own points', or the links' below and theirs."""
    out, below = [], 0.0
    for k in reversed(range(len(group.joints))):
        offset, own = group.offsets[k], group.points[k]
        own_reach = float(np.sqrt(np.max(np.sum(own**2, axis=0)))) if own.shape[1] else 0.0
        below = max(own_reach, below)
        out.append(below)
        below += float(np.linalg.norm(offset))
    return out[::-1]


def nlerp(q0: np.ndarray, q1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Blender's play of LINEAR quaternion keys (4, m): each component blended (its f-curves), then normalised."""
    q = q1 - q0  # q0 + s (q1 - q0), in place: one temporary, not four (the same operations)
    q *= s
    q += q0
    q /= np.sqrt(_dot(q, q))
    return q


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Quaternions' (4, m) dot products, written out (``np.sum(axis=0)`` is slower on these shapes)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]


def _apart(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``1 - |a . b|`` of unit quaternions (4, m): ``1 - cos(angle / 2)``, the angle between them either sign."""
    return np.maximum(1.0 - np.abs(_dot(a, b)), 0.0)  # not below 0 by rounding


def _apart_of(angle_deg: float) -> float:
    return 1.0 - math.cos(math.radians(angle_deg) / 2.0)


Frames = np.ndarray | slice
"""Frame indices, or a slice of them (the neighbours' pass: views, no copies)."""
Error = Callable[[Frames, Frames, Frames, np.ndarray], np.ndarray]


def group_error(group: Group, rotations: dict[int, np.ndarray], baked: np.ndarray, root: np.ndarray | None = None,
                world: np.ndarray | None = None, max_turn_deg: float = 180.0) -> Error:  # fmt: skip
    """The error (in units of its tolerance, the largest measure's) at frames ``f`` between keys ``lo``, ``hi``.

    ``rotations``: joint -> (4, n) baked quaternions; ``baked``: (3, P, n) the group's points
    as baked, in its frame of reference (the root's group: every point in the root's frame,
    and ``root`` (3, n) its translation, ``world`` (3, P, n) the points in the world).  Keys
    more than ``max_turn_deg`` apart fail (just, at the middle).
    """
    angle_unit, wide = _apart_of(ANGLE_TOLERANCE_DEG), _apart_of(max_turn_deg)
    tolerance = group.tolerance_m
    channels = [rotations[j] for j in group.joints]
    if not baked.shape[1]:  # the angles alone: a joint turning as another does (the trunk's) errs as it does
        channels = _distinct(channels)
    stacked = np.stack(channels, axis=1)  # (4, joints, n): the joints at once
    # How far a joint's turn by an angle a can move a point at most: 2 sin(a / 2) times its lever.
    reach = np.sqrt(np.max(np.sum(baked * baked, axis=0), axis=0)) if group.translation else None
    levers = np.array(_levers(group))[:, None]

    def error(f: Frames, lo: Frames, hi: Frames, s: np.ndarray) -> np.ndarray:
        q0, q1 = _at(stacked, lo), _at(stacked, hi)
        q = nlerp(q0, q1, s)
        cosine = np.minimum(np.abs(_dot(q, _at(stacked, f))), 1.0)  # cos(angle / 2), (joints, m)
        # The angle measure is monotonic in the angle (sqrt(1 - cos(a / 2)) ~ a / sqrt(8)).
        worst = np.sqrt((1.0 - np.min(cosine, axis=0)) / angle_unit)
        too_far = (_apart(q0, q1) > wide).any(axis=0)
        if too_far.any():  # too far a turn for slerp and Blender's blend to agree: split in the middle
            np.maximum(worst, np.where(too_far, 1.0 + 1e-6 * (1.0 - np.abs(2.0 * s - 1.0)), 0.0), out=worst)
        if not baked.shape[1]:  # no points to keep: the angles alone
            return worst
        chord = 2.0 * np.sqrt(1.0 - cosine * cosine)
        bound = chord[0] * reach[f] if reach is not None else np.sum(chord * levers, axis=0)  # metres
        quats = list(np.moveaxis(q, 1, 0))
        if group.translation and root is not None:
            moved = root[:, lo] + s * (root[:, hi] - root[:, lo])
            bound += np.sqrt(np.sum((moved - root[:, f]) ** 2, axis=0))
        # The points by forward kinematics only where the angles pass and the bound does not.
        need = np.flatnonzero((worst <= 1.0) & (bound > tolerance))
        np.maximum(worst, np.minimum(bound, tolerance) / tolerance, out=worst)
        if not len(need):
            return worst
        # A run of frames (the neighbours' pass) mostly needing them: posed at every frame of it, on views
        # (gathering the points costs more than posing the few frames that need none); else those only.
        whole = isinstance(f, slice) and 2 * len(need) > len(worst)
        fn: Frames = f if whole else (f if isinstance(f, np.ndarray) else np.arange(f.start, f.stop))[need]
        qs = quats if whole else [q[:, need] for q in quats]
        if group.translation and root is not None and world is not None:
            off = rotate(qs[0][:, None], _at(baked, fn))
            off += (moved if whole else moved[:, need])[:, None]
            off -= _at(world, fn)
        else:
            off = chain_points(group.offsets, qs, group.points)
            off -= _at(baked, fn)
        off *= off
        distance = np.sqrt(np.max(np.sum(off, axis=0), axis=0))
        if whole:
            distance = distance[need]
        worst[need] = np.maximum(worst[need], distance / tolerance)
        return worst

    return error


def _distinct(channels: list[np.ndarray]) -> list[np.ndarray]:
    """The quaternion channels (4, n) but those equal to an earlier one, or to its inverse, either sign.

    Their angles' errors are the same floats (negating a component is exact, and the
    dot products' terms are the same products), so the largest is found without them.
    """
    kept: list[np.ndarray] = []
    for q in channels:
        if not any(np.array_equal(q[:3], k[:3] * sign) and np.array_equal(q[3], k[3] * (sign * flip))
                   for k in kept for sign in (1.0, -1.0) for flip in (1.0, -1.0)):  # fmt: skip
            kept.append(q)
    return kept


def _at(a: np.ndarray, frames: Frames) -> np.ndarray:
    """``a[:, :, frames]``: a slice's view, or a ``take`` of indices (gathered faster than by indexing)."""
    return a[:, :, frames] if isinstance(frames, slice) else np.take(a, frames, axis=2)


def _player_times(times: np.ndarray) -> np.ndarray:
    """The frames' times as the player sees them (the file's float32), for the blend's weights."""
    return np.asarray(times, dtype=np.float32).astype(np.float64)


def _between_neighbours(t: np.ndarray, error: Error) -> np.ndarray:
    """Per frame, whether its two neighbours' chord holds it (the first and last: never), a chunk at a time."""
    n = len(t)
    held = np.zeros(n, dtype=bool)
    if n > 2:
        s = (t[1:-1] - t[:-2]) / (t[2:] - t[:-2])
        for c in range(1, n - 1, _CHUNK):  # a chunk at a time: the temporaries (memory)
            d = min(c + _CHUNK, n - 1)
            held[c:d] = error(slice(c, d), slice(c - 1, d - 1), slice(c + 1, d + 1), s[c - 1:d - 1]) <= 1.0  # NaN: not
    return held


def fewest_frames(times: np.ndarray, error: Error, still: tuple[np.ndarray, np.ndarray] | None = None,
                  subdivide: bool = True) -> np.ndarray:  # fmt: skip
    """Indices of the frames to key (the first and last always), LINEAR between them within the tolerances.

    ``error``: ``group_error``'s.  Adaptive subdivision (Douglas and Peucker): a segment
    between two keys is checked at every frame inside it, with the times as the player sees
    them (float32), and split at its worst frame while any strays; a segment within
    tolerance is done, so the work is O(n log n) in the frames.  A frame that its two
    neighbours' chord misses is a key from the start (a swinging leg's most frames: one
    pass finds them).  In a run of fewer than ``SHORT_RUN`` frames their chords hold, every
    other frame is left out, each then between two keys, its neighbours, as checked (at most
    a frame or two more than the subdivision would keep, none of its passes); the subdivision
    works on the longer runs only (not at all unless ``subdivide``: every run halved, each frame
    checked once).  A failing segment is split at its worst frame, and each side in as many
    pieces as a smooth curve would need (a chord's error grows as its length squared).
    ``still``: ``still_frames``' masks, the edges keys whatever, the frames inside none.
    """
    t = _player_times(times)
    held = _between_neighbours(t, error)
    edges, inside = still if still is not None else (np.zeros(len(t), dtype=bool),) * 2
    held &= ~edges & ~inside
    frame = np.arange(len(t))
    starts = held & ~np.concatenate([[False], held[:-1]])
    run = np.cumsum(starts)  # each held frame's run, numbered from 1
    long_run = held & (np.bincount(run, weights=held)[run] >= SHORT_RUN) & subdivide
    offset = frame - np.maximum.accumulate(np.where(starts, frame, 0))  # from the run's first frame
    kept = (~held & ~inside) | (held & ~long_run & (offset % 2 == 1))
    k = np.flatnonzero(kept)
    lo, hi = k[:-1], k[1:]
    todo = long_run[lo + 1]  # the spans over a long run (a short run's are done: one frame each, checked)
    lo, hi = lo[todo], hi[todo]
    full = np.zeros(len(lo), dtype=bool)  # the segments whose every frame is checked this pass
    while len(lo):
        inner = hi - lo > 1
        lo, hi, full = lo[inner], hi[inner], full[inner]
        if not len(lo):
            break
        # A long segment is first checked at ``_SAMPLES`` of its frames only: most fail there, cheaply.
        stride = np.where(full, 1, np.maximum(1, (hi - lo) // _SAMPLES))
        count = (hi - lo - 1) // stride
        first = np.cumsum(count) - count
        seg = np.repeat(np.arange(len(lo)), count)
        a, b = lo[seg], hi[seg]
        f = a + stride[seg] * (np.arange(len(seg)) - first[seg] + 1)
        ta = t[a]
        s = (t[f] - ta) / (t[b] - ta)
        e = np.concatenate([np.empty(0), *(error(f[c:c + _CHUNK], a[c:c + _CHUNK], b[c:c + _CHUNK], s[c:c + _CHUNK])
                                           for c in range(0, len(f), _CHUNK))])  # fmt: skip
        e[np.isnan(e)] = np.inf  # a non-finite pose fails (and is refused, naming it, when written)
        worst = np.maximum.reduceat(e, first)
        failing = worst > 1.0
        recheck = ~failing & (stride > 1)  # within tolerance at the samples: every frame next
        hits = np.flatnonzero(e == worst[seg])  # ``seg`` is sorted: the first hit of each segment
        at = f[hits[np.searchsorted(seg[hits], np.flatnonzero(failing))]]
        lo_f, hi_f = lo[failing], hi[failing]
        margin = np.maximum(1, np.floor(_EDGE * (hi_f - lo_f)).astype(np.intp))
        at = np.clip(at, lo_f + margin, hi_f - margin)
        # Each side of the split in pieces short enough to pass were the curve smooth (a chord's error grows
        # as its length squared): a smooth span needs a pass or two, not one per halving.
        grow = np.sqrt(np.minimum(worst[failing], _MOST_PIECES**2)) / (hi_f - lo_f)
        sides_lo, sides_hi = np.concatenate([lo_f, at]), np.concatenate([at, hi_f])
        length = sides_hi - sides_lo
        count = np.clip(np.ceil(length * np.concatenate([grow, grow]) * _PIECES), 1, np.maximum(length, 1))
        new_lo, new_hi = _pieces(sides_lo, sides_hi, count.astype(np.intp))
        kept[new_hi] = True
        lo = np.concatenate([new_lo, lo[recheck]])
        hi = np.concatenate([new_hi, hi[recheck]])
        full = np.concatenate([np.zeros(len(new_lo), dtype=bool), np.ones(int(recheck.sum()), dtype=bool)])
    return np.flatnonzero(kept)


def _pieces(lo: np.ndarray, hi: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each segment ``lo``-``hi`` cut in ``count`` (at most its length) nearly equal pieces: their ends."""
    seg = np.repeat(np.arange(len(lo)), count)
    k = np.arange(len(seg)) - (np.cumsum(count) - count)[seg]
    span = (hi - lo)[seg]
    return lo[seg] + span * k // count[seg], lo[seg] + span * (k + 1) // count[seg]


def still_frames(*channels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Masks of the frames where the channels (each (c, m)) start or stop holding still, and of those inside.

    The edges are keys, so that a still span is exact: between two equal keys LINEAR holds the
    pose exactly (a held pause stands, not drifting within the tolerance toward the next move),
    and the frames inside need no key and no check.
    """
    m = channels[0].shape[1]
    same = np.ones(max(m - 1, 0), dtype=bool)  # frame k equals frame k + 1
    for c in channels:
        same &= (c[:, 1:] == c[:, :-1]).all(axis=0)
    edges, inside = np.zeros(m, dtype=bool), np.zeros(m, dtype=bool)
    edges[np.flatnonzero(same[1:] != same[:-1]) + 1] = True  # a run of equal frames begins or ends at these
    inside[1:-1] = same[1:] & same[:-1]
    return edges, inside & ~edges


def figure_groups(figure: sk.Figure, axes: np.ndarray) -> list[Group]:
    """The figure's channel groups: the root (translation and hips), each leg, the trunk, each arm bone.

    ``axes``: the file's axes as a rotation of the world's (glTF: ``gltf._WORLD_TO_GLTF``).
    """
    c = axes
    offsets = sk.rest_offsets(figure) @ c.T
    rest = sk.rest_positions(figure)
    index = sk.JOINTS.index
    # The root's and a leg's add up at the feet; the upper body keeps its angles (a wrist's tolerance
    # is a thigh's 0.5 degree times its shorter lever: docs/keyframes.md, "The figure's keys").
    share = POSITION_TOLERANCE_M / 2
    none = np.zeros((3, 0))

    def heads(*names: str) -> np.ndarray:
        return np.array([offsets[index(n)] for n in names]).T.reshape(3, -1)

    groups = [Group("root", (0,), (np.zeros(3),), (none,), share, translation=True)]
    foot_length = sk.PROPORTIONS["foot_length"] * figure.height_m
    for side, (upper, lower, foot, toes) in sk.LEG_JOINTS.items():
        heel = np.array([rest[foot][0], -sk.HEEL_FRACTION * foot_length, 0.0])
        tip = rest[toes] + sk.end_site_offsets(figure)[sk.JOINTS[toes]]
        sole = (np.array([rest[toes], tip, heel]) - rest[foot]) @ c.T  # ball, toe tip, heel
        groups.append(Group(f"{side} leg", (upper, lower, foot), (offsets[upper], offsets[lower], offsets[foot]),
                            (heads(sk.JOINTS[lower]), heads(sk.JOINTS[foot]), sole.T), share))  # knee, ankle, sole
    trunk = tuple(index(name) for name in TRUNK)
    groups.append(Group("trunk", trunk, tuple(offsets[j] for j in trunk), (none,) * len(trunk), share))
    for upper, lower, _hand in sk.ARM_JOINTS.values():
        for j in (upper, lower):  # each bone its own keys: the elbow turns less
            groups.append(Group(sk.JOINTS[j], (j,), (offsets[j],), (none,), share))
    return groups


def fit_figure(figure: sk.Figure, axes: np.ndarray, times: np.ndarray, root: np.ndarray,
               read: Callable[[int, int, int], np.ndarray], max_turn_deg: float) -> list[tuple[Group, np.ndarray]]:
    """Each group of ``figure_groups`` and the frames it keys, fitted ``BLOCK_FRAMES`` at a time.

    ``axes``: as ``figure_groups``; ``times``: the frames' times; ``root``: (n, 3) the root's
    translation (glTF axes); ``read(j, start, stop)``: joint ``j``'s baked quaternions (glTF
    axes) at frames ``start:stop``, (m, 4); ``max_turn_deg``: the most a joint turns from a
    key to the next, where Blender's blend and slerp agree (``gltf.MAX_LINEAR_TURN_DEG``).
    """
    groups = figure_groups(figure, axes)
    legs = [g for g in groups if g.name.endswith(" leg")]
    n = len(times)
    kept = [np.zeros(n, dtype=bool) for _ in groups]
    for start in range(0, max(n - 1, 1), BLOCK_FRAMES):
        stop = min(start + BLOCK_FRAMES, n - 1) + 1  # each block ends on the next one's first frame
        t = times[start:stop]

        def quaternions(g: Group, start: int = start, stop: int = stop) -> dict[int, np.ndarray]:
            return {j: np.ascontiguousarray(read(j, start, stop).T, dtype=np.float64) for j in g.joints}

        # A group's data at a time (memory): the legs first, their points as baked kept for the root's.
        in_hips = [np.broadcast_to(np.array([g.offsets[0] for g in legs]).T[:, :, None], (3, len(legs), stop - start))]
        for g, mask in zip(groups, kept, strict=True):
            if g.translation:
                continue
            mine = quaternions(g)
            baked = chain_points(g.offsets, [mine[j] for j in g.joints], g.points)
            if g in legs:
                in_hips.append(baked)
            error = group_error(g, mine, baked, max_turn_deg=max_turn_deg)
            mask[start + fewest_frames(t, error, still_frames(*mine.values()),
                                            g.name not in MOST_KEYED)] = True
        # The root's points in the hips frame: the hip joints and the legs' (the upper body: its angles only).
        (root_group, root_mask), points = (groups[0], kept[0]), np.concatenate(in_hips, axis=1)
        del in_hips
        mine = quaternions(root_group)
        root_part = np.asarray(root[start:stop], dtype=np.float32).T.astype(np.float64)  # as the file stores it
        world = root_part[:, None] + rotate(mine[0][:, None], points)
        error = group_error(root_group, mine, points, root_part, world, max_turn_deg)
        root_mask[start + fewest_frames(t, error, still_frames(mine[0], root_part),
                                                 root_group.name not in MOST_KEYED)] = True
    return [(g, np.flatnonzero(mask)) for g, mask in zip(groups, kept, strict=True)]

"""The context of a reproduction: where the object is and how the task frames are posed.

For the paper's skill the context is the object's position o (one point per hand, eq. 1). For a
task-parameterized skill it is every frame's pose: the object's (its rotation turns the per-hand
grasp points and the hands' targets with it) and the other frames' (a goal...). What the
controller needs from it: the frames' origins for each hand, stacked over the frames (the o of
y = x − o, one block per frame) and the frames' rotations (to pose the targets, :meth:`Targets.posed`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..learning.frames import OBJECT, check_transforms, hand_views, is_rotated, rotate_hands, with_orientation_rows
from ..util.checks import finite_array


def object_vector(object_position, n_hands: int) -> np.ndarray:
    """o of eq. 1 as (3 n_hands,): a (3,) point is used for every hand, a (3 n_hands,) is taken as is."""
    o = finite_array("object_position", object_position, ndim=1)
    if o.shape == (3,):
        return np.concatenate([o] * n_hands) if n_hands > 1 else o
    if o.shape != (3 * n_hands,):
        raise ValueError(f"object_position must have 3 values (one point for every hand) or {3 * n_hands} (one per hand), got {o.shape}")
    return o


def object_vectors(object_positions, n_hands: int) -> np.ndarray:
    """(B, 3 n_hands) object points of B contexts: a (B, 3) array is used for every hand."""
    o = finite_array("object_positions", object_positions, ndim=2)
    if o.shape[1] == 3:
        return np.tile(o, (1, n_hands))
    if o.shape[1] != 3 * n_hands:
        raise ValueError(f"object_positions must be (B, 3) or (B, {3 * n_hands}), got {o.shape}")
    return o


@dataclass(frozen=True, eq=False)
class Contexts:
    """B contexts of a skill.

    Attributes
    ----------
    o : (B, 3 n_hands) the object's point for each hand, metres
    origins : (B, n_x · P) each frame's origin for each hand (the o of y = x − o), metres, 0 in the
        orientation coordinates of hands held in orientation (n_x = 3 n_hands without them)
    rotations : (B, P, 3, 3) each frame's rotation
    frames : dict name → (B, 4, 4), the frames' poses (world ← frame); {} for the paper's skill
    """

    o: np.ndarray
    origins: np.ndarray
    rotations: np.ndarray
    frames: dict

    @property
    def B(self) -> int:
        return self.o.shape[0]

    def one(self, b: int = 0) -> dict:
        """The frames' poses of context b, name → (4, 4)."""
        return {name: T[b] for name, T in self.frames.items()}


def contexts(skill, n_hands: int, object_positions, frames=None) -> Contexts:
    """The :class:`Contexts` of B object positions and, for a task-parameterized skill, frame poses.

    Parameters
    ----------
    skill : Skill
    n_hands : int
    object_positions : (B, 3) or (B, 3 n_hands) metres, or None when ``frames`` gives the object's
        pose (the per-hand points are then that pose applied to the skill's object offsets; given
        too, they must agree with it)
    frames : dict name → (B, 4, 4) world ← frame, or None. A task-parameterized skill needs a pose
        for each of its frames but the object's, whose default is its translation-only form at the
        object position (no rotation). The paper's skill takes none.

    Raises
    ------
    ValueError
        An unknown or missing frame, a frame for a skill without frames, shapes that do not match,
        or object positions that disagree with the object frame.
    """
    frames = dict(frames or {})
    names = skill.frames
    if names is None:
        if frames:
            raise ValueError(f"the skill was learned without task frames (its demonstrations' object never turned and "
                             f"no other frame was recorded), so it takes no frames; got {sorted(frames)}")
        o = object_vectors(object_positions, n_hands)
        return Contexts(o, with_orientation_rows(o, skill.n_x), unturned(o.shape[0]), {})
    unknown = sorted(set(frames) - set(names))
    if unknown:
        raise ValueError(f"unknown frames {unknown}: the skill's frames are {names}")
    missing = [f for f in names if f != OBJECT and f not in frames]
    if missing:
        raise ValueError(f"the skill needs the pose of its frames {missing} (4×4 transforms world ← frame)")
    B = None if object_positions is None else np.shape(object_positions)[0]
    poses = {}
    for name, T in frames.items():
        T = np.asarray(T, dtype=float)
        T = check_transforms(f"frames[{name!r}]", T[None] if T.ndim == 2 else T)
        if B is None:
            B = T.shape[0]
        if T.shape[0] != B:
            raise ValueError(f"frames[{name!r}] has {T.shape[0]} poses for {B} contexts")
        poses[name] = T
    offsets = skill.object_offsets.reshape(-1)
    if OBJECT in poses:
        T = poses[OBJECT]
        o = np.tile(T[:, :3, 3], (1, n_hands)) + np.stack([rotate_hands(R, offsets) for R in T[:, :3, :3]])
        if object_positions is not None:
            given = object_vectors(object_positions, n_hands)
            gap = float(np.abs(given - o).max())
            if gap > 1e-6:
                raise ValueError(f"object_position disagrees with frames['object'] by {1e3 * gap:.3f} mm (the object's "
                                 "grasp points are its pose applied to the skill's object offsets); give one of them")
    else:
        if object_positions is None:
            raise ValueError("give the object's position or its pose frames['object']")
        o = object_vectors(object_positions, n_hands)
        T = np.tile(np.eye(4), (o.shape[0], 1, 1))
        T[:, :3, 3] = o[:, :3] - offsets[:3]
        poses[OBJECT] = T
    origins = [o] + [np.tile(poses[f][:, :3, 3], (1, n_hands)) for f in names[1:]]
    origins = [with_orientation_rows(v, skill.n_x) for v in origins]
    rotations = np.stack([poses[f][:, :3, :3] for f in names], axis=1)
    if skill.n_x > 3 * n_hands and is_rotated(rotations, 1e-9):
        raise ValueError("the skill holds hands in orientation, whose coordinates are not taken in a frame: "
                         "its frames cannot turn (give poses without rotation)")
    return Contexts(o, np.concatenate(origins, axis=1), rotations, {f: poses[f] for f in names})


def unturned(B: int) -> np.ndarray:
    """The rotations (B, 1, 3, 3) of B contexts of the paper's skill: its one frame never turns
    (identities, read-only)."""
    return _UNTURNED if B == 1 else np.broadcast_to(_UNTURNED, (B, 1, 3, 3))


_UNTURNED = np.eye(3)[None, None]
_UNTURNED.flags.writeable = False


def context(skill, n_hands: int, object_position, frames=None) -> Contexts:
    """The :class:`Contexts` (B = 1) of one object position (3,) or (3 n_hands,) (or None, see
    :func:`contexts`) and frame poses name → (4, 4)."""
    positions = None if object_position is None else object_vector(object_position, n_hands)[None]
    batch = None if frames is None else {name: np.asarray(T, float)[None] if np.ndim(T) == 2 else T for name, T in frames.items()}
    if batch:
        for name, T in batch.items():
            if np.shape(T) != (1, 4, 4):
                raise ValueError(f"frames[{name!r}] must be one 4×4 transform, got shape {np.shape(T)[1:] if np.ndim(T) == 3 else np.shape(T)}")
    return contexts(skill, n_hands, positions, batch)


def frame_velocity(object_velocity, ctx: Contexts, n_hands: int) -> np.ndarray:
    """ȯ of the frames' origins (3 n_hands · P,), metres per step, for context 0 of ``ctx``: the
    object's (3,) or (3 n_hands,) velocity (None: 0, as in the paper) for its block, 0 for the other
    frames (they stay where they are)."""
    odot = np.zeros(3 * n_hands) if object_velocity is None else object_vector(object_velocity, n_hands)
    return np.concatenate([odot, np.zeros(ctx.origins.shape[1] - len(odot))])  # orientation rows: 0


def frame_views(x, ctx: Contexts) -> np.ndarray:
    """The hands x (..., T, 3 n_hands) of context 0 of ``ctx`` (or of each of its B contexts, for x
    (B, T, 3 n_hands)) seen from every frame, stacked: (..., T, 3 n_hands · P), metres; x − o for
    the paper's skill."""
    x = np.asarray(x, float)
    batched = x.ndim == 3 and ctx.B > 1
    if not ctx.frames:  # the paper's skill: one frame that never turns, y = x − o (eq. 1)
        return x - (ctx.origins[:, None, :] if batched else ctx.origins[0])
    nh3 = x.shape[-1]
    P = ctx.rotations.shape[1]
    views = []
    for f in range(P):
        origin = ctx.origins[:, f * nh3:(f + 1) * nh3]
        R = ctx.rotations[:, f]
        if batched:
            views.append(hand_views(x, origin[:, None, :], R))
        else:
            views.append(hand_views(x, origin[0], R[0]))
    return np.concatenate(views, axis=-1)

"""Constraints on the step unknown u: each gives (G, h) meaning G u ≤ h, and/or (A, b) meaning A u = b."""

from __future__ import annotations

import numpy as np

from ..util.checks import finite_array
from ..util.derived import derived_of


#: rad/s: the speed bounds of :class:`AccelerationLimits` are widened by this, so that a posture a
#: round-off beyond a joint limit (a QP's tolerance) may still stand still at the next step.
ROUNDOFF = 1e-9


def per_joint(name: str, values, robot) -> np.ndarray:
    """A bound given once for every joint (a scalar) or per joint, as (n_joints,) floats; a bound
    for another number of joints is refused, naming the constraint."""
    if values.ndim == 1 and values.shape != (robot.n_joints,):
        raise ValueError(f"{name} bounds {values.size} joints; the robot has {robot.n_joints}")
    return np.broadcast_to(values, (robot.n_joints,)).astype(float)


class Constraint:
    """Base class: override :meth:`inequalities` and/or :meth:`equalities`.

    The rows are linear in the step unknown u, built at ``state`` (θ_{j−1}, its hands and
    Jacobian); θ after the step is ``state.theta + state.S @ u``. ``rate`` says what the rows bound:
    False (default) — the posture reached (a position limit, a half-space: at a linearisation
    point θ̄ the rows bound θ = θ̄ + S u); True — the step θ_j − θ_{j−1} = S u itself (a velocity
    limit). The whole-horizon optimiser uses exactly this protocol, so a user's constraint works
    there as in the greedy controller.
    """

    name = "constraint"
    rate = False
    #: whether the constraint adds the sliding step's pushes to a greedy step's cost (:meth:`pushes`)
    slide = False

    def posture_bounds(self, robot):
        """(lower, upper) joint bounds (n_joints,) this constraint puts on every posture, or None."""
        return None

    def hand_rows(self, robot):
        """(C, d) when the constraint is C x ≤ d on the hand coordinates x (``robot.n_x``,: the stacked
        hand positions, metres, then any orientation coordinates) —
        exact in any kinematics evaluator (the horizon's casadi NLP uses it) — or None."""
        return None

    def step_bounds(self, robot):
        """(n_joints,) rad/s when the constraint is abs(θ̇_i) ≤ bound_i, or None."""
        return None

    def acceleration_bounds(self, robot):
        """(n_joints,) rad/s² when the constraint bounds each joint's change of speed per second
        (:class:`AccelerationLimits`), or None."""
        return None

    def distance_model(self, robot):
        """The arrays of compiled distance rows (:meth:`pbdqp.qp.Collisions.distance_model`), or None."""
        return None

    def fixed_rows(self, n_u: int):
        """(G, h) when the constraint is G u ≤ h with G and h that do not depend on the state, or None.

        A constraint that answers one of :meth:`posture_bounds`, :meth:`step_bounds`,
        :meth:`acceleration_bounds`, :meth:`hand_rows`, :meth:`distance_model` or :meth:`fixed_rows` (and builds its
        :meth:`inequalities` from it) can run inside the compiled rollout; any other runs on the
        Python path.
        """
        return None

    def pushes(self, theta, S, u_star, u, P, q) -> int:
        """Add terms to a greedy step's cost ½uᵀPu − qᵀu (P, q changed in place) from the step's
        unconstrained and constrained solutions u_star and u, at θ; returns how many (0: none, the
        step stands). Called only when :attr:`slide` is True (:class:`pbdqp.qp.Collisions`'s
        sliding step)."""
        return 0

    def arc_corrected(self, theta, S, u, G, h) -> int:
        """Tighten in place this constraint's rows G u ≤ h of a greedy step at θ by what the step u
        missed at the posture it reaches (rows linear in u, a motion that is not); returns how many
        rows (0: none, the step stands). :class:`pbdqp.qp.Collisions`'s distance rows do."""
        return 0

    def inequalities(self, state):
        """(G, h) with G u ≤ h, or None."""
        return None

    def equalities(self, state):
        """(A, b) with A u = b, or None."""
        return None

    def __repr__(self):
        return self.name


class JointLimits(Constraint):
    """lower + margin ≤ θ_{j−1} + S u ≤ upper − margin (radians).

    Parameters
    ----------
    robot : Robot, optional; its limits (default: the robot being controlled)
    lower, upper : (n_joints,) explicit limits, radians (override the robot's)
    margin : float ≥ 0, radians kept clear of each limit
    """

    def __init__(self, robot=None, lower=None, upper=None, margin: float = 0.0):
        self.robot = robot
        self.lower = None if lower is None else finite_array("lower", lower, ndim=1)
        self.upper = None if upper is None else finite_array("upper", upper, ndim=1)
        if self.lower is not None and self.upper is not None and np.any(self.lower > self.upper):
            raise ValueError("joint limits: lower must not exceed upper")
        if not margin >= 0:
            raise ValueError(f"margin must be ≥ 0, got {margin}")
        self.margin = float(margin)
        self.name = "JointLimits"

    def posture_bounds(self, robot):
        """(lower + margin, upper − margin), radians (:meth:`bounds`)."""
        return self.bounds(robot)

    def bounds(self, robot):
        """(lower + margin, upper − margin) (n_joints,) radians, new arrays."""
        lower, upper = self.kept_bounds(robot)
        if self.margin == 0.0:  # new arrays as with a margin, without numpy's ~0.6 µs per Python scalar of lower + 0.0
            return lower.copy(), upper.copy()
        return lower + self.margin, upper - self.margin

    def kept_bounds(self, robot):
        """(lower, upper) as kept (the robot's or the given ones, before the margin; not copies: read only)."""
        robot = self.robot or robot
        lower = robot.lower if self.lower is None else self.lower
        upper = robot.upper if self.upper is None else self.upper
        if lower.shape != (robot.n_joints,) or upper.shape != (robot.n_joints,):
            raise ValueError(f"joint limits must have {robot.n_joints} values, got {lower.shape} and {upper.shape}")
        return lower, upper

    def inequalities(self, state):
        lower, upper = self.kept_bounds(state.robot)
        if self.margin != 0.0:
            lower, upper = lower + self.margin, upper - self.margin
        return state.space.two_sided, np.concatenate([upper - state.theta, state.theta - lower])


class VelocityLimits(Constraint):
    """abs(θ̇_i) ≤ max_velocity_i, i.e. abs(S u + lag) ≤ max_velocity · dt per step: the command's
    change from the last command (``state.lag`` = θ_measured − the last command; 0 when the
    controller is fed its own commands, as in :func:`pbdqp.reproduce`), the speed a robot's
    interface checks.

    Parameters
    ----------
    max_velocity : float or (n_joints,), rad/s
    """

    def __init__(self, max_velocity):
        self.max_velocity = finite_array("max_velocity", max_velocity, ndim=(0, 1))
        if np.any(self.max_velocity <= 0):
            raise ValueError("max_velocity must be > 0")
        self.name = "VelocityLimits"

    rate = True

    @classmethod
    def from_robot(cls, robot, fraction: float = 1.0) -> "VelocityLimits":
        """The robot's own limits, ``fraction`` × its URDF's ``<limit velocity>`` of each joint
        (:attr:`Robot.max_velocity`), rad/s."""
        fraction = float(fraction)
        if not 0 < fraction <= 1:
            raise ValueError(f"fraction must be in (0, 1], got {fraction}")
        limits = cls(fraction * robot.max_velocity)
        limits.name = f"VelocityLimits({robot.urdf_path.name})"
        return limits

    def step_bounds(self, robot):
        """max_velocity for every joint, rad/s (a new array)."""
        return self.kept_step_bounds(robot).copy()

    def kept_step_bounds(self, robot):
        """:meth:`step_bounds` as kept (made once per number of joints; read only)."""
        kept = self.__dict__.setdefault("_per_joint", {})
        if robot.n_joints not in kept:
            kept[robot.n_joints] = per_joint(self.name, self.max_velocity, robot)
        return kept[robot.n_joints]

    def inequalities(self, state):
        bound = self.kept_step_bounds(state.robot) * state.dt
        return state.space.two_sided, np.concatenate([bound - state.lag, bound + state.lag])


class AccelerationLimits(Constraint):
    """Each joint speeds up by at most max_acceleration_i · dt per step; it may always slow down.

    With v the last command's joint velocity (rad/s; 0 at the start: the arm at rest, so a motion
    ramps up from standstill), the command's velocity (S u + lag) / dt stays in
    [min(v − a dt, 0), max(v + a dt, 0)] (widened by :data:`ROUNDOFF`) for every joint: speeding up in either direction is bounded
    by a, braking down to standstill is not. The interval always holds 0, so the bound never makes a
    step infeasible together with joint limits and velocity limits (a joint about to hit its limit
    can stop); a reversal passes through standstill.

    Parameters
    ----------
    max_acceleration : float or (n_joints,), rad/s²
    """

    rate = True

    def __init__(self, max_acceleration):
        self.max_acceleration = finite_array("max_acceleration", max_acceleration, ndim=(0, 1))
        if np.any(self.max_acceleration <= 0):
            raise ValueError("max_acceleration must be > 0")
        self.name = "AccelerationLimits"

    @classmethod
    def from_robot(cls, robot, seconds: float = 0.2) -> "AccelerationLimits":
        """A bound that takes ``seconds`` to reach each joint's URDF velocity limit from rest:
        a_i = max_velocity_i / seconds, rad/s² (URDFs carry no acceleration limits)."""
        seconds = float(seconds)
        if not seconds > 0:
            raise ValueError(f"seconds must be > 0, got {seconds}")
        limits = cls(robot.max_velocity / seconds)
        limits.name = f"AccelerationLimits({robot.urdf_path.name}, {seconds:g} s to full speed)"
        return limits

    def acceleration_bounds(self, robot):
        """max_acceleration for every joint, rad/s²."""
        return per_joint(self.name, self.max_acceleration, robot)

    def speed_interval(self, robot, velocity, dt):
        """(lower, upper) (n_joints,) rad/s the step's velocity must stay in after ``velocity`` (n_joints,)."""
        a = self.acceleration_bounds(robot) * dt
        return np.minimum(velocity - a, 0.0) - ROUNDOFF, np.maximum(velocity + a, 0.0) + ROUNDOFF

    def inequalities(self, state):
        lower, upper = self.speed_interval(state.robot, state.velocity, state.dt)
        return state.space.two_sided, np.concatenate([upper * state.dt - state.lag, -lower * state.dt + state.lag])


def robot_limits(robot, acceleration_time: float = 0.2) -> list:
    """The limits every motion keeps by default (``limits=True``): the robot's joint limits, its
    URDF's velocity limits, and an acceleration bound reaching those speeds from rest in
    ``acceleration_time`` seconds (:class:`JointLimits`, :meth:`VelocityLimits.from_robot`,
    :meth:`AccelerationLimits.from_robot`). Made once per robot and time, and kept with the robot."""
    kept = derived_of(robot)
    cache = kept.setdefault("robot_limits", {})
    key = float(acceleration_time)
    if key not in cache:
        # JointLimits() takes the limits of the robot it controls, this one: kept beside the robot, the
        # limits refer to no robot (a reference back would keep the robot alive for ever)
        cache[key] = (JointLimits(), VelocityLimits.from_robot(robot), AccelerationLimits.from_robot(robot, key))
        # the identities of every limit made here (kept alive by the cache: no other object takes one)
        kept["robot_limit_ids"] = frozenset(id(c) for made in cache.values() for c in made)
    return list(cache[key])


def farthest_outside(robot, theta, constraints):
    """(gap, joint k, limit, above) of the joint of θ (n_joints,) radians farthest outside the posture
    bounds of ``constraints`` (:meth:`Constraint.posture_bounds`), or None when θ is within them all:
    why a step from θ can be infeasible (a posture farther outside than a step may move)."""
    worst = None
    for c in constraints:
        bounds = c.posture_bounds(robot)
        if bounds is None:
            continue
        lo, hi = (np.asarray(b, float) for b in bounds)
        gap = np.maximum(theta - hi, lo - theta)
        k = int(np.argmax(gap))
        if gap[k] > 1e-9 and (worst is None or gap[k] > worst[0]):
            worst = (float(gap[k]), k, float(hi[k] if theta[k] > hi[k] else lo[k]), bool(theta[k] > hi[k]))
    return worst


def outside_sentence(robot, theta, constraints, name: str = "theta") -> str | None:
    """A sentence naming :func:`farthest_outside`'s joint of ``name`` (θ), or None within the bounds."""
    worst = farthest_outside(robot, theta, constraints)
    if worst is None:
        return None
    gap, k, limit, above = worst
    return (f"{name} lies outside the joint limits: joint {robot.joint_names[k]!r} at {theta[k]:.4f} rad is {gap:.4f} rad "
            f"{'above its upper' if above else 'below its lower'} limit {limit:.4f} rad, farther than one step can bring it back")


class HalfSpace(Constraint):
    """normalᵀ x_hand(θ_j) ≥ offset, linearised at θ_{j−1}: e.g. a hand stays above the table.

    With a barrier ``gain`` γ < 1 it is a discrete control barrier instead of the hard row: with
    b(θ) = normalᵀ x_hand(θ) − offset, a step may take only γ of the margin that is left,
    b(θ_j) ≥ (1 − γ) b(θ_{j−1}) (linearised), so the hand slows down as it nears the plane and
    approaches it geometrically (γ = 1: the hard row, which a step may reach in one go). A barrier
    runs on the Python path (the compiled rows are the hard ones).

    Parameters
    ----------
    hand : int or str, the hand (index or frame name)
    normal : (3,) direction, pointing into the allowed side
    offset : float, metres
    gain : float in (0, 1], the barrier gain γ (default 1: the hard row)
    """

    def __init__(self, hand, normal, offset: float, gain: float = 1.0):
        self.hand = hand
        normal = finite_array("normal", normal, ndim=1)
        if normal.shape != (3,) or not np.linalg.norm(normal) > 0:
            raise ValueError(f"normal must be a non-zero 3-vector, got {normal}")
        self.normal = normal
        self.offset = float(offset)
        self.gain = float(gain)
        if not 0 < self.gain <= 1:
            raise ValueError(f"HalfSpace: the barrier gain must lie in (0, 1], got {gain}")
        self.name = f"HalfSpace({hand})" if self.gain == 1 else f"HalfSpace({hand}, barrier gain {self.gain:g})"

    def hand_index(self, robot) -> int:
        """The index of the constrained hand among the robot's hands."""
        if isinstance(self.hand, str):
            if self.hand not in robot.hand_names:
                raise ValueError(f"unknown hand {self.hand!r}; the robot's hands are {robot.hand_names}")
            return robot.hand_names.index(self.hand)
        if not 0 <= int(self.hand) < robot.n_hands:
            raise ValueError(f"hand index {self.hand} out of range 0..{robot.n_hands - 1}")
        return int(self.hand)

    def plane_rows(self, robot):
        """C x ≤ d with C = −normalᵀ on the hand's rows, d = −offset."""
        k = self.hand_index(robot)
        C = np.zeros((1, robot.n_x))
        C[0, 3 * k: 3 * k + 3] = -self.normal
        return C, np.array([-self.offset])

    def hand_rows(self, robot):
        """:meth:`plane_rows` for the hard row (gain 1); None for a barrier (it bounds the step, not x)."""
        return self.plane_rows(robot) if self.gain == 1 else None

    def inequalities(self, state):
        C, d = self.plane_rows(state.robot)  # linearised at θ_{j−1}: C J̃ S u ≤ γ (d − C x)
        return C @ state.JS, self.gain * (d - C @ state.x)


class LinearInequality(Constraint):
    """Any G u ≤ h given directly in the step unknown u (a bound on the step: ``rate = True``)."""

    rate = True

    def __init__(self, G, h, name: str = "LinearInequality"):
        self.G = finite_array("G", G, ndim=2)
        self.h = finite_array("h", h, ndim=1)
        if self.G.shape[0] != self.h.shape[0]:
            raise ValueError(f"G {self.G.shape} and h {self.h.shape} must have the same number of rows")
        self.name = name

    def distance_model(self, robot):
        """The arrays of compiled distance rows (:meth:`pbdqp.qp.Collisions.distance_model`), or None."""
        return None

    def fixed_rows(self, n_u: int):
        """(G, h) as given; G must have n_u columns."""
        if self.G.shape[1] != n_u:
            raise ValueError(f"{self.name}: G has {self.G.shape[1]} columns but the unknown u has {n_u}")
        return self.G, self.h

    def inequalities(self, state):
        return self.fixed_rows(state.n_u)

"""What every motion of a skill on a robot settles before its first step: the decision space by
default, the constraints it keeps (the robot's own limits unless ``limits=False``), the backend,
the start posture, and the constraints as the compiled kernel's arrays.

:func:`pbdqp.reproduce`, :func:`pbdqp.reproduce_batch`, :func:`pbdqp.optimize_trajectory` and
:class:`pbdqp.Controller` all start here. What depends only on the skill and the robot is made
once and kept with them (the robot's limits and their kernel arrays, like the targets, decision
spaces and step weights kept with the skill), so a call pays only for what its context changes.
"""

from __future__ import annotations

import numpy as np

from ..qp.constraints import robot_limits
from ..util.checks import finite_array, instances
from . import kernels
from .kernels.rows import constraint_parts
from ..util.derived import derived_of


#: The default decision space of every controller (reproduce, reproduce_batch, optimize_trajectory,
#: Controller, ``pbdqp run``): all joints (u = θ̇), the directions never demonstrated damped. Measured
#: beside the paper's latent space (benchmarks/default_controller.py): inside the demonstrated spread
#: both meet every grasp and goal within 1 cm on HOAP-2, the Panda and Baxter, within a millimetre of
#: each other; from a measured start posture off the demonstrated joint subspace only the joint space
#: can move back onto it (the latent steps θ̇ = A^θ u keep the offset to the end).
DEFAULT_SPACE = "joint"


def start_posture(start, robot, theta0, constraints=()):
    """θ at t_0 (a new array): the generalised θ̂_0 ``start`` (n,) radians
    (:attr:`pbdqp.control.plan.SkillPlan.start`) by default, clipped into the posture bounds among
    ``constraints`` (the generalised posture may sit just outside a limit the demonstrations
    touched); a given θ0 — where the arm is — is used as it is, in both spaces (the latent
    controller's steps θ̇ = A^θ u keep its part off the latent subspace)."""
    if theta0 is not None:
        return given_start(robot, theta0).copy()
    theta = np.array(start, float)
    for c in constraints:
        box = c.posture_bounds(robot)
        if box is not None:
            theta = np.minimum(np.maximum(theta, box[0]), box[1])  # np.clip's numbers, without its Python wrapper
    return theta


def given_start(robot, theta0):
    """A given start posture checked: (n_joints,) finite radians (a ValueError names theta0, the
    expected and the given shapes); None stays None."""
    if theta0 is None:
        return None
    theta0 = finite_array("theta0", theta0, ndim=1)
    if theta0.shape != (robot.n_joints,):
        raise ValueError(f"theta0 must have shape ({robot.n_joints},), one angle per joint of the robot "
                         f"({', '.join(robot.joint_names)}), got {theta0.shape}")
    return theta0


def motion_constraints(robot, constraints, limits) -> list:
    """The constraints a motion keeps: the robot's own limits (:func:`pbdqp.qp.robot_limits`) unless
    ``limits`` is False, then ``constraints``."""
    if not isinstance(limits, bool):
        raise TypeError(f"limits must be True or False, got {limits!r}")
    return (robot_limits(robot) if limits else []) + instances("constraints", constraints)


def resolve_solver(solver: str, constraints) -> str:
    """The backend a controller uses: ``"auto"`` is the paper's ``"analytic"`` step without
    constraints and the dual active-set QP (``"active_set"``, compiled) with them; any other name
    is taken as it is. A constrained analytic step is refused."""
    if not isinstance(solver, str):
        raise TypeError(f"solver must be a solver's name such as 'auto' or 'daqp', got {type(solver).__name__} "
                        "(a Controller takes the object's position in reset(object_position), not as an argument)")
    if solver == "auto":
        return "active_set" if constraints and kernels.available() else ("daqp" if constraints else "analytic")
    if solver == "analytic" and constraints:
        raise ValueError("the analytic solver handles no constraints (the robot's limits are kept by default: "
                         "limits=False is the paper's unconstrained step); choose a QP solver ('active_set', 'daqp', ...) "
                         "or 'auto'")
    return solver


def compiled_rows(t, robot, solver, constraints, n_u, tasks=None, engine="auto", slack=None, fallback=None,
                  settings=None, extra_tasks=()):
    """The constraints as the compiled kernel's arrays (:func:`constraint_rows`, for steps at the
    skill's times ``t`` (T,) seconds) when a step can run compiled — the "analytic" or "active_set" solver, the tasks of eq. 13 (no ``tasks``, no
    ``extra_tasks``), engine "auto", no slack, fallback or settings, numba importable, constraints
    that compile — else None."""
    if tasks is None and not extra_tasks and solver in ("analytic", "active_set") and engine == "auto" and slack is None \
            and fallback is None and not settings and kernels.available():
        return constraint_rows(constraints, robot, n_u, t)
    return None


def constraint_rows(constraints, robot, n_u: int, t):
    """:func:`pbdqp.control.kernels.constraint_arrays` of ``constraints`` for steps at times t (T,)
    seconds; made once and kept with the robot when the constraints are the robot's own limits
    (:func:`pbdqp.qp.robot_limits`, the same objects at every call, which pbdqp never changes). A
    user's own constraints are read at every call (a changed attribute is seen at the next call):
    what they give (:func:`pbdqp.control.kernels.rows.constraint_parts`) is asked anew, and only
    its assembly into the kernel's arrays is kept, under those very values (the last
    :data:`KEPT_ROWS` sets; not for a distance model, whose state is its own)."""
    key = [n_u, np.asarray(t, float).tobytes()]
    if own_limits(robot, constraints):  # kept beside the robot: the arrays and the limits refer to no robot
        return kept_pinned(derived_of(robot).setdefault("constraint_rows", {}), tuple(key), list(constraints),
                           lambda: kernels.constraint_arrays(constraints, robot, n_u, np.diff(t)))
    parts = constraint_parts(constraints, robot, n_u)
    if parts is None:
        return None
    for kind, value in parts:  # each part's kind, then the bytes of its arrays (one flat tuple)
        if kind == "distance":
            return kernels.constraint_arrays(constraints, robot, n_u, np.diff(t), parts=parts)
        key.append(kind)
        if isinstance(value, tuple):
            key.extend([np.asarray(v, float).tobytes() for v in value])
        else:
            key.append(np.asarray(value, float).tobytes())
    key = tuple(key)
    store = derived_of(robot).setdefault("user_rows", {})
    rows = store.get(key)
    if rows is None:
        if len(store) >= KEPT_ROWS:
            store.pop(next(iter(store)))
        rows = store[key] = kernels.constraint_arrays(constraints, robot, n_u, np.diff(t), parts=parts)
    return rows


#: How many assemblies of a user's own constraints are kept per robot (the most recent).
KEPT_ROWS = 8


def kept_pinned(store: dict, key: tuple, pinned: list, make):
    """``make()``, kept in ``store`` under ``key`` and the identities of ``pinned``, which are kept
    with the value (so that their ids cannot be taken by other objects). A store kept beside an
    object (:func:`pbdqp.util.derived.derived_of`) must not pin that object: the entry would keep
    it alive."""
    key = key + tuple(map(id, pinned))
    if key not in store:
        store[key] = (list(pinned), make())
    return store[key][1]


def own_limits(robot, constraints) -> bool:
    """Whether ``constraints`` are all among the robot's own limits (:func:`pbdqp.qp.robot_limits`, made once per robot,
    which keeps their identities with the robot)."""
    return derived_of(robot).get("robot_limit_ids", frozenset()).issuperset(map(id, constraints))

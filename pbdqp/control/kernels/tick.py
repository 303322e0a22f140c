"""One compiled step from a measured posture: the compiled tick of :class:`pbdqp.Controller`
(:mod:`pbdqp.control.engines`), the rollout kernel run over one step from the controller's phase."""

from __future__ import annotations

import numpy as np

from ...kinematics import compiled
from ...kinematics.compiled import kernel_array
from .launch import CLOCK, failure, skill_arrays, with_extra_tasks
from .phase import new_wait
from .rows import no_constraints

if compiled.available():
    from numba import njit
    from numba.core import types
    from numba.experimental import structref

    from .rollout import rollout_serial

    @structref.register
    class StepArgsType(types.StructRef):
        """numba type of :class:`StepArgs`."""

        def preprocess_fields(self, fields):
            return tuple((name, types.unliteral(t)) for name, t in fields)

    class StepArgs(structref.StructRefProxy):
        """The arguments of one compiled step held by the compiled code: a call passes one object
        instead of some fifty arrays (their unboxing would cost more than the step). The arrays are
        shared with Python: write the posture into ``th`` and read the command from ``theta``."""

    structref.define_proxy(StepArgs, StepArgsType, ["th", "prior", "O", "Odot", "tree", "skill", "cons", "wait", "theta", "X", "Y",
                                                    "H", "phases", "lengths", "failed", "codes", "n_active", "iters"])

    @njit(cache=True, error_model="numpy")
    def step_from(args, o, odot, velocity, lag, dt, phase, advance, pace, wait):
        """One step of context 0 of ``args`` (a :class:`StepArgs`) from its posture ``th`` at the
        (fractional) skill step ``phase``, the phase advancing by at most ``advance`` skill steps
        (``pace``: :func:`pbdqp.control.phase.pace`): the tick's inputs (the frames' origins o and
        their motion odot (n_y,), the last command's velocity and the posture's lag (n,), the
        tick's dt seconds, the phase's wait (4,), read back after the step) written into ``args``, then
        :func:`pbdqp.control.kernels.rollout.rollout_serial` run over one step. Returns (done, H,
        iterations, active rows, the phase reached); done is False (nothing run) when the posture
        has a value that is not finite. (The inputs written and the numbers read here, not from
        Python: a dozen item accesses from Python cost more than the step's dispatch.)"""
        th = args.th
        for i in range(th.shape[0]):
            if not np.isfinite(th[i]):
                return False, 0.0, 0, 0, 0.0
        for i in range(o.shape[0]):
            args.O[0, i] = o[i]
            args.Odot[0, i] = odot[i]
        for i in range(th.shape[0]):
            args.prior[0, i] = velocity[i]
            args.prior[1, i] = lag[i]
        for i in range(wait.shape[0]):
            args.wait[0, i] = wait[i]
        cons = args.cons
        dts = cons[4]
        dts[min(int(phase), dts.shape[0] - 1)] = dt
        args.failed[0] = -1
        A_th, m_th, A_x, m_x, A_y, m_y, S, xi_th, xi_x, xi_y, W_th, W_x, W_y, P_const, WM_theta, RA_hand, AzW_y, Wx_step, \
            aim_th, aim_x, aim_y, homing, frames = args.skill
        rollout_serial(phase, advance, 1, False, True, args.th, args.prior, args.O, args.Odot, args.tree, A_th, m_th, A_x, m_x, A_y, m_y, S,
                       xi_th, xi_x, xi_y, W_th, W_x, W_y, P_const, WM_theta, RA_hand, AzW_y, Wx_step, aim_th, aim_x, aim_y, homing, frames, cons,
                       pace, args.wait, args.theta, args.X, args.Y, args.H, args.phases, args.lengths, args.failed, args.codes,
                       args.n_active, args.iters)
        for i in range(wait.shape[0]):
            wait[i] = args.wait[0, i]
        return True, args.H[0, 0], args.iters[0, 0], args.n_active[0, 0], args.phases[0, 1]


class CompiledStep:
    """One step of the rollout kernel from a measured posture: the compiled tick of
    :class:`pbdqp.Controller` (the same compiled code as :func:`rollout_contexts`, run over one
    step from the controller's phase instead of over the whole skill).

    Parameters
    ----------
    tg, weights, tree : as :func:`rollout_contexts`
    constraints : arrays of :func:`constraint_arrays` (None: none); their dt is set per call
    extras : the extra tasks' (terms, frames) of :func:`pbdqp.qp.compiled_step.compiled_extras`, or None
    """

    def __init__(self, tg, weights, tree, constraints=None, extras=None):
        n, nh3, ny, T = weights.S.shape[0], tg.A["x"].shape[0], tg.A["y"].shape[0], tg.T
        self.T = T
        self.tree = tree.arrays()
        self.skill = skill_arrays(tg, weights) if extras is None else with_extra_tasks(skill_arrays(tg, weights), extras, offset=0)
        arrays = no_constraints(n, nh3, weights.S.shape[1], T - 1) if constraints is None else constraints
        self.dts = np.zeros(max(T - 1, 1))
        self.cons = arrays[:4] + (self.dts,) + tuple(arrays[5:])
        self.O, self.Odot, self.th, self.prior = np.empty((1, ny)), np.empty((1, ny)), np.empty(n), np.zeros((2, n))
        self.zero = np.zeros(n)  # a velocity or lag not given: 0
        self.theta, self.X, self.Y = np.empty((1, 2, n)), np.empty((1, 2, nh3)), np.empty((1, 2, ny))
        self.H, self.phases = np.empty((1, 2)), np.empty((1, 2))
        self.lengths = np.zeros(1, dtype=np.int64)
        self.failed, self.codes = np.full(1, -1, dtype=np.int64), np.zeros(1, dtype=np.int64)
        self.n_active, self.iters = np.zeros((1, 1), dtype=np.int64), np.zeros((1, 1), dtype=np.int64)
        self.outputs = (self.theta, self.X, self.Y, self.H, self.phases, self.lengths, self.failed, self.codes, self.n_active, self.iters)
        self.wait = new_wait(1)
        self.args = StepArgs(self.th, self.prior, self.O, self.Odot, self.tree, self.skill, self.cons, self.wait, *self.outputs)

    def __call__(self, o, odot, phase: float, advance: float, dt: float, velocity=None, lag=None, pace=CLOCK, wait=None):
        """The command (n,) of the step from the posture written in ``self.th`` at the (fractional)
        skill step ``phase``, the phase advancing by at most ``advance`` steps (by exactly that on the
        clock's ``pace``), with H at that posture against the targets at ``phase``, the solver
        iterations, the active rows and the phase reached: returns (command, H, iterations,
        n_active, phase), or None when the posture is not finite; a failed step raises as
        :func:`rollout_contexts`. ``velocity`` (n,) rad/s is the last command's joint velocity
        (default 0: at rest), for the acceleration bound; ``lag`` (n,) radians the measured posture
        less the last command (default 0), for the bounds on the command's velocity; ``wait`` (4,)
        the phase's wait (:func:`pbdqp.control.kernels.phase.waited_rate`), updated in place
        (default: none, not kept)."""
        zero = self.zero
        if wait is None:
            wait = new_wait()
        done, H, iterations, n_active, reached = step_from(
            self.args, kernel_array(o, float), kernel_array(odot, float), zero if velocity is None else kernel_array(velocity, float),
            zero if lag is None else kernel_array(lag, float), float(dt), float(phase), float(advance), pace, wait)
        if not done:
            return None
        if self.failed[0] >= 0:
            raise failure(f"step {int(self.failed[0])} of {self.T - 1}", int(self.codes[0]))
        return self.theta[0, 1].copy(), H, iterations, n_active, reached

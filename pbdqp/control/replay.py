"""A computed reproduction played back as joint commands, tick by tick: what a robot's position
controller is sent when the motion was planned or optimised ahead (:func:`pbdqp.planning.detour`,
:func:`pbdqp.optimize_trajectory`) rather than stepped by :class:`pbdqp.Controller`.

:class:`Replay` has the Controller's tick protocol (``reset``, ``step``, ``done``, ``j``), so the
same loops drive it (:meth:`pbdqp.sim.MujocoScene.run`). The command at the replay's time τ is the
reproduction's posture at τ (linear between its postures); the robot's servos track it. Paced (the
default), τ waits for an arm that lags as the skill's phase does (:mod:`pbdqp.control.phase`): each
tick advances τ by rate(e) dt, with e the largest distance of a hand from where the last command
puts it, in units of :data:`TRACKING`, and the phase's own rate (1 within the tolerance,
1 / (1 + PHASE_GAIN (e − 1)²) beyond); a replay gives up after MAX_DURATION times its duration.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .kernels.phase import rate
from .phase import MAX_DURATION, PHASE_GAIN

if TYPE_CHECKING:
    from ..kinematics.robot import Robot
    from ..learning.model import Skill
    from .reproduction import Reproduction


#: metres a hand may lag the replay's command before the replay waits for it
TRACKING = 0.01


class Replay:
    """Play ``reproduction`` (of ``skill`` on ``robot``) back as commands, one per tick.

    Parameters
    ----------
    reproduction : Reproduction, its postures θ (N, n_joints) at its times t (N,) s, aimed at its
        phase (N,) (the skill's step each posture was aimed at)
    skill, robot : the skill and the robot it was computed for
    paced : bool, wait for a lagging arm (module docstring); False: τ is the clock

    Attributes
    ----------
    j : float, the skill step the current command is aimed at (the reproduction's phase at τ)
    tau : float, seconds of the reproduction commanded so far; elapsed : float, seconds since :meth:`reset`
    """

    def __init__(self, reproduction: Reproduction, skill: Skill, robot: Robot, paced: bool = True):
        theta = np.asarray(reproduction.theta, float)
        if theta.ndim != 2 or theta.shape[1] != robot.n_joints:
            raise ValueError(f"the reproduction's postures are {theta.shape}, not (N, {robot.n_joints}) for {robot!r}")
        self.reproduction, self.skill, self.robot = reproduction, skill, robot
        self._t = np.asarray(reproduction.t, float) - float(reproduction.t[0])
        self._phase = (np.arange(len(theta), dtype=float) if reproduction.phase is None
                       else np.asarray(reproduction.phase, float))
        self._theta, self.paced = theta, bool(paced)
        self.j, self.tau, self.elapsed, self.command = 0.0, 0.0, 0.0, theta[0].copy()

    @property
    def finished(self) -> bool:
        """Whether the reproduction's last posture has been commanded."""
        return self.tau >= self._t[-1] - 1e-9

    @property
    def done(self) -> bool:
        """Finished, or given up waiting (MAX_DURATION times the reproduction's duration)."""
        return self.finished or self.elapsed >= MAX_DURATION * self._t[-1] - 1e-9

    def reset(self, object_position: ArrayLike | None = None, theta0: ArrayLike | None = None, frames: dict | None = None,
              **_) -> np.ndarray:
        """Start over: returns the first posture. The object and frames were fixed when the motion
        was computed; they are taken for the protocol's sake (a ``theta0`` is refused: the motion
        starts where it was computed from)."""
        if theta0 is not None:
            raise ValueError("a Replay starts at its reproduction's first posture; compute the motion from theta0 instead")
        self.j, self.tau, self.elapsed, self.command = 0.0, 0.0, 0.0, self._theta[0].copy()
        return self.command.copy()

    def step(self, theta_measured: ArrayLike | None = None, object_position: ArrayLike | None = None,
             dt: float | None = None, **_) -> np.ndarray:
        """The command (n_joints,) after ``dt`` seconds (default one step of the skill): the
        reproduction's posture at τ, τ advanced by dt (paced: by rate(e) dt, e from the measured
        posture ``theta_measured`` (n_joints,) radians, where the robot is now)."""
        dt = float(self.skill.t[1] - self.skill.t[0]) if dt is None else float(dt)
        if not dt > 0:
            raise ValueError(f"dt must be seconds > 0, got {dt}")
        advance = dt
        if self.paced and theta_measured is not None:
            measured = np.asarray(theta_measured, float)
            if measured.shape != (self.robot.n_joints,):
                raise ValueError(f"theta_measured must be ({self.robot.n_joints},), got {measured.shape}")
            lag = (self.robot.hands(measured) - self.robot.hands(self.command))[:3 * self.robot.n_hands].reshape(-1, 3)
            advance *= rate(float(np.linalg.norm(lag, axis=1).max()) / TRACKING, PHASE_GAIN)
        self.elapsed += dt
        self.tau = min(self.tau + advance, float(self._t[-1]))
        self.j = float(np.interp(self.tau, self._t, self._phase))
        self.command = np.array([np.interp(self.tau, self._t, self._theta[:, i]) for i in range(self._theta.shape[1])])
        return self.command.copy()

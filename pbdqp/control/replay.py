"""A computed reproduction played back as joint commands, tick by tick: what a robot's position
controller is sent when the motion was planned or optimised ahead (:func:`pbdqp.planning.detour`,
:func:`pbdqp.optimize_trajectory`) rather than stepped by :class:`pbdqp.Controller`.

:class:`Replay` has the Controller's tick protocol (``reset``, ``step``, ``done``, ``j``), so the
same loops drive it (:meth:`pbdqp.sim.mujoco_scene.MujocoScene.run`). Between the hands' commands
it is open loop: the command at the replay's time τ is the reproduction's posture at τ (linear
between its postures), whatever the measured posture; the robot's servos track it. Where a hand's
command changes (the gripper closes or opens), τ waits until every hand is within :data:`GATE` of
where the command puts it (at most :data:`MAX_WAIT` s), so an arm that lags its command does not
close the gripper beside the object or drop it short of the goal. (Pacing the whole motion by the
hands' lag, as the skill's phase does, was tried: on the Panda in MuJoCo the stop-and-go it gave the
servos doubled the hand's largest lag, 24 → 45 mm, and made the arm touch a wall it otherwise
passed.)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

#: metres: how near its command every hand must be before a hand's command changes
GATE = 0.003
#: seconds the replay waits at most at a change of a hand's command
MAX_WAIT = 1.0

if TYPE_CHECKING:
    from ..kinematics.robot import Robot
    from ..learning.model import Skill
    from .reproduction import Reproduction


class Replay:
    """Play ``reproduction`` (of ``skill`` on ``robot``) back as commands, one per tick.

    Parameters
    ----------
    reproduction : Reproduction, its postures θ (N, n_joints) at its times t (N,) s, aimed at its
        phase (N,) (the skill's step each posture was aimed at)
    skill, robot : the skill and the robot it was computed for

    Attributes
    ----------
    j : float, the skill step the current command is aimed at (the reproduction's phase at τ)
    tau : float, seconds of the reproduction commanded; elapsed : float, seconds since :meth:`reset`
    """

    def __init__(self, reproduction: Reproduction, skill: Skill, robot: Robot):
        theta = np.asarray(reproduction.theta, float)
        if theta.ndim != 2 or theta.shape[1] != robot.n_joints:
            raise ValueError(f"the reproduction's postures are {theta.shape}, not (N, {robot.n_joints}) for {robot!r}")
        self.reproduction, self.skill, self.robot = reproduction, skill, robot
        self._t = np.asarray(reproduction.t, float) - float(reproduction.t[0])
        self._phase = (np.arange(len(theta), dtype=float) if reproduction.phase is None
                       else np.asarray(reproduction.phase, float))
        self._theta = theta
        self._closed = skill.hand_commands() > 0.5  # (T, n_hands)
        self.j, self.tau, self.elapsed, self.command, self._waited = 0.0, 0.0, 0.0, theta[0].copy(), 0.0

    @property
    def done(self) -> bool:
        """Whether the reproduction's last posture has been commanded."""
        return self.tau >= self._t[-1] - 1e-9

    def reset(self, object_position: ArrayLike | None = None, theta0: ArrayLike | None = None, frames: dict | None = None,
              **_) -> np.ndarray:
        """Start over: returns the first posture. The object and frames were fixed when the motion
        was computed; they are taken for the protocol's sake (a ``theta0`` is refused: the motion
        starts where it was computed from)."""
        if theta0 is not None:
            raise ValueError("a Replay starts at its reproduction's first posture; compute the motion from theta0 instead")
        self.j, self.tau, self.elapsed, self.command, self._waited = 0.0, 0.0, 0.0, self._theta[0].copy(), 0.0
        return self.command.copy()

    def step(self, theta_measured: ArrayLike | None = None, object_position: ArrayLike | None = None,
             dt: float | None = None, **_) -> np.ndarray:
        """The command (n_joints,) after ``dt`` seconds (default one step of the skill): the
        reproduction's posture at τ + dt, linear between its postures; where a hand's command changes
        there, the same command until the hands measured (``theta_measured``, (n_joints,) radians)
        are within :data:`GATE` of it (module docstring)."""
        dt = float(self.skill.t[1] - self.skill.t[0]) if dt is None else float(dt)
        if not dt > 0:
            raise ValueError(f"dt must be seconds > 0, got {dt}")
        self.elapsed += dt
        tau = min(self.tau + dt, float(self._t[-1]))
        j = float(np.interp(tau, self._t, self._phase))
        last = len(self._closed) - 1
        changes = not np.array_equal(self._closed[min(int(round(self.j)), last)], self._closed[min(int(round(j)), last)])
        if changes and theta_measured is not None and self._waited < MAX_WAIT - 1e-9:
            measured = np.asarray(theta_measured, float)
            if measured.shape != (self.robot.n_joints,):
                raise ValueError(f"theta_measured must be ({self.robot.n_joints},), got {measured.shape}")
            lag = (self.robot.hands(measured) - self.robot.hands(self.command))[:3 * self.robot.n_hands].reshape(-1, 3)
            if np.linalg.norm(lag, axis=1).max() > GATE:
                self._waited += dt
                return self.command.copy()
        self._waited = 0.0 if not changes else self._waited
        self.tau, self.j = tau, j
        self.command = np.array([np.interp(tau, self._t, self._theta[:, i]) for i in range(self._theta.shape[1])])
        return self.command.copy()

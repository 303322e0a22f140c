"""The state a controller step is built from: where the last step left the robot, and the skill's targets."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(eq=False)
class StepState:
    """Everything a task or constraint needs at step j (computing θ_j from θ_{j−1}).

    Attributes
    ----------
    j : int, the step being computed, 1 ≤ j < T
    theta : (n_joints,) θ_{j−1}, radians
    x : (3 n_hands,) hand positions FK(θ_{j−1}), metres
    J_tilde : (3 n_hands, n_joints) hand Jacobian J̃(θ_{j−1})
    space : DecisionSpace, the unknown u and its input map θ̇ = S u (latent: S = A^θ; joint: S = I)
    xi : dict name → ξ_{j−1}, the current latent coordinates of θ, x, y
    targets : metric.Targets of the skill
    robot : Robot
    dt : float, t_j − t_{j−1}, seconds
    object_velocity : (3 n_hands,) ȯ, metres per step (zero in the paper)
    velocity : (n_joints,) the last command's joint velocity, rad/s (zero at the start: the arm at rest)
    lag : (n_joints,) θ_{j−1} (measured) less the last command, radians (zero when the controller is
        fed its own commands); the bounds on the command's velocity shift by it
    hold : bool, whether a posture already within a distance margin may hold (go no deeper) rather
        than leave it in this step (True: a controller step, which must stay feasible; the
        whole-horizon optimiser sets False: its rows are strict)
    phase : the skill step the step aims at, when it is not ``j`` (the whole horizon's steps on a
        paced grid); None: j
    """

    j: int
    theta: np.ndarray
    x: np.ndarray
    J_tilde: np.ndarray
    space: object
    xi: dict
    targets: object
    robot: object
    dt: float
    object_velocity: np.ndarray
    velocity: np.ndarray | None = None
    lag: np.ndarray | None = None
    hold: bool = True
    phase: float | None = None
    _cache: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.velocity is None:
            self.velocity = np.zeros(len(self.theta))
        if self.lag is None:
            self.lag = np.zeros(len(self.theta))

    @property
    def skill_step(self) -> int:
        """The skill step this step aims at (``phase`` rounded, else ``j``)."""
        return self.j if self.phase is None else int(np.rint(self.phase))

    @property
    def S(self) -> np.ndarray:
        """(n_joints, n_u) input map θ̇ = S u of the decision space."""
        return self.space.S

    @property
    def n_u(self) -> int:
        """Size of the unknown u."""
        return self.space.n_u

    @property
    def JS(self) -> np.ndarray:
        """J̃ S: hand velocity per unit u, (3 n_hands, n_u)."""
        if "JS" not in self._cache:
            self._cache["JS"] = self.J_tilde @ self.S
        return self._cache["JS"]

    def frame(self, frame: str):
        """(placement (pinocchio.SE3, world ← frame), Jacobian (6, n_joints) in the frame's own axes)
        of the URDF frame ``frame`` at θ_{j−1} (:meth:`pbdqp.Robot.frame_kinematics`), made once per
        state and frame."""
        key = ("frame", frame)
        if key not in self._cache:
            placements, jacobians = self.robot.frame_kinematics(self.theta, [self.robot.frame_id(frame)])
            self._cache[key] = placements[0], jacobians[0]
        return self._cache[key]

    @property
    def hand_map(self) -> np.ndarray:
        """A^xᵀ J̃ S: latent hand velocity ξ̇^x per unit u (= J of eq. 6 in the latent space)."""
        if "hand" not in self._cache:
            self._cache["hand"] = self.space.hand_map(self.targets.A["x"], self.J_tilde)
        return self._cache["hand"]

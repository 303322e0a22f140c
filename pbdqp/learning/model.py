"""What to imitate: a trajectory model per variable set and the learned skill (paper IV–V, Table II)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..util.checks import finite_array
from .alignment import align as align_demos
from .demos import DemoSet, check_same_robot
from .latent import PCA
from .mixture import GMM, TimedBMM, select_by_bic
from ..util.npzio import load_npz, save_npz

FORMAT_VERSION = 1
VARIABLES = ("theta", "x", "y")


@dataclass(frozen=True, eq=False)
class Reference:
    """The generalised trajectory of one variable set (GMR at every time step).

    Attributes
    ----------
    t : (T,) seconds
    latent_mean : (T, D) ξ̂_s; latent_cov : (T, D, D) Σ̂_s
    mean : (T, d) A ξ̂ + X̄; cov : (T, d, d) A Σ̂ Aᵀ (rank D)
    """

    t: np.ndarray
    latent_mean: np.ndarray
    latent_cov: np.ndarray
    mean: np.ndarray
    cov: np.ndarray


class TrajectoryModel:
    """PCA (IV-B) then a time-augmented GMM on [t, ξ] chosen by BIC (V-A, V-C), for one variable set.

    Attributes
    ----------
    pca : PCA
    gmm : GMM or None (None when the variable never changes: D = 0)
    bic_scores : dict K → S_BIC
    n, T, d : data shape
    """

    def __init__(self, pca: PCA, gmm: GMM | None, bic_scores: dict, shape: tuple[int, int, int], t_range=(0.0, 1.0)):
        self.pca, self.gmm, self.bic_scores = pca, gmm, dict(bic_scores)
        self.n, self.T, self.d = (int(v) for v in shape)
        self.t_range = (float(t_range[0]), float(t_range[1]))

    @classmethod
    def fit(cls, t, X, variance: float = 0.98, max_components: int = 10, seed: int = 0, reg: float = 1e-6,
            length: float | None = None) -> "TrajectoryModel":
        """Fit on demonstrations X (n, T, d) sampled at times t (T,) seconds; ``length`` as in :meth:`PCA.fit`."""
        t = finite_array("t", t, ndim=1)
        X = finite_array("X", X, ndim=3)
        n, T, d = X.shape
        if t.shape != (T,):
            raise ValueError(f"t must have shape ({T},) to match X {X.shape}, got {t.shape}")
        if n < 2:
            raise ValueError(f"at least 2 demonstrations are needed, got {n}")
        if T < 2:
            raise ValueError(f"at least 2 time steps are needed, got {T}")
        pca = PCA.fit(X.reshape(-1, d), variance=variance, length=length)
        if pca.n_components == 0:
            return cls(pca, None, {}, X.shape, (t[0], t[-1]))
        xi = pca.project(X)  # (n, T, D)
        data = np.column_stack([np.tile(t, n), xi.reshape(-1, pca.n_components)])
        floor = reg * data.var(axis=0)  # relative covariance floor: reg × the variance of each column
        gmm, scores = select_by_bic(GMM.fit, data, max_components=max_components, seed=seed, reg=floor)
        return cls(pca, gmm, scores, X.shape, (t[0], t[-1]))

    @property
    def n_latent(self) -> int:
        """D − 1 of Table II: the latent spatial dimension."""
        return self.pca.n_components

    @property
    def n_components(self) -> int:
        """K, the number of Gaussians (0 when D − 1 = 0)."""
        return 0 if self.gmm is None else self.gmm.n_components

    def reference(self, t=None, covariance: str = "total") -> Reference:
        """GMR at times t (default: the T demonstrated steps) → :class:`Reference`.

        ``covariance`` is "total" (moment matching, default) or "beta2" (the paper's rule), see :func:`learn`.
        """
        t = np.linspace(*self.t_range, self.T) if t is None else finite_array("t", t, ndim=1)
        D = self.n_latent
        if self.gmm is None:
            latent_mean, latent_cov = np.zeros((len(t), 0)), np.zeros((len(t), 0, 0))
        else:
            latent_mean, latent_cov = self.gmm.regress(t, in_dims=(0,), covariance=covariance)
        A = self.pca.A
        mean = self.pca.reconstruct(latent_mean) if D else np.tile(self.pca.mean, (len(t), 1))
        cov = A @ latent_cov @ A.T
        return Reference(t, latent_mean, latent_cov, mean, cov)

    # -------------------------------------------------------------- arrays for saving
    def arrays(self, prefix: str) -> dict:
        out = {prefix + "pca_mean": self.pca.mean, prefix + "pca_A": self.pca.A,
               prefix + "pca_eigenvalues": self.pca.eigenvalues, prefix + "pca_explained": self.pca.explained}
        if self.gmm is not None:
            out.update(self.gmm.arrays(prefix + "gmm_"))
        return out

    def meta(self) -> dict:
        return {"shape": [self.n, self.T, self.d], "t_range": list(self.t_range),
                "bic_scores": {str(k): v for k, v in self.bic_scores.items()}, "has_gmm": self.gmm is not None}

    @classmethod
    def from_arrays(cls, arrays: dict, prefix: str, meta: dict) -> "TrajectoryModel":
        pca = PCA(arrays[prefix + "pca_mean"], arrays[prefix + "pca_A"], arrays[prefix + "pca_eigenvalues"], arrays[prefix + "pca_explained"])
        gmm = None
        if meta["has_gmm"]:
            gmm = GMM(arrays[prefix + "gmm_priors"], arrays[prefix + "gmm_means"], arrays[prefix + "gmm_covariances"])
        return cls(pca, gmm, {int(k): v for k, v in meta["bic_scores"].items()}, meta["shape"], meta["t_range"])


#: Shortest run of one hand state in :meth:`Skill.hand_commands`, steps.
HAND_MIN_RUN = 3


class Skill:
    """A learned skill: one TrajectoryModel for θ, x and y, and a TimedBMM for the hands h.

    A task-parameterized skill (learned from demonstrations with task frames, see
    :attr:`DemoSet.task_parameterized`) has, in place of the paper's y, one TrajectoryModel per
    task frame: ``models["y"]`` for the hands seen from the object frame, ``models["y:NAME"]`` from
    frame NAME; at reproduction each is mapped through its frame's pose and the controller weighs
    them all (their product, Calinon 2016).

    Attributes
    ----------
    t : (T,) seconds
    theta, x, y : TrajectoryModel
    frames : list of frame names (``["object", ...]``) of a task-parameterized skill, else None
    object_offsets : (n_hands, 3) metres, the per-hand object points in the object frame
    h : TimedBMM or None (None when no hand ever changes state; ``h_constant`` then holds it)
    h_bic_scores : dict K → S_BIC
    demos : DemoSet the skill was learned from (aligned)
    """

    def __init__(self, t, models: dict, h_model, h_bic_scores: dict, h_constant, demos: DemoSet | None, settings: dict,
                 robot: dict | None = None, frames=None, object_offsets=None):
        self.t = np.asarray(t, dtype=float)
        self.models = dict(models)
        self.h = h_model
        self.h_bic_scores = dict(h_bic_scores)
        self.h_constant = None if h_constant is None else np.asarray(h_constant, dtype=float)
        self.demos = demos
        self.settings = dict(settings)
        self._robot = robot if robot is not None else (demos.meta.get("robot") if demos is not None else None)
        self._references = {}
        self._hand_proba = None
        self._accepted_robot = None  # the robot object check_robot last accepted
        self.frames = None if frames is None else [str(f) for f in frames]
        n_hands = self.n_hands
        self.object_offsets = np.zeros((n_hands, 3)) if object_offsets is None else np.asarray(object_offsets, float).reshape(n_hands, 3)

    @property
    def n_hands(self) -> int:
        """Number of hands (of the hand model h)."""
        return len(self.h_constant) if self.h is None else self.h.p.shape[1]

    @property
    def n_x(self) -> int:
        """Length of the hand coordinates x: 3 per hand, 3 more per hand held in orientation."""
        return self.models["x"].d

    @property
    def frame_models(self) -> list[str]:
        """The names of the models of the hands seen from the task frames, in frame order:
        ``["y"]`` for the paper's skill, ``["y", "y:goal", ...]`` for a task-parameterized one."""
        return ["y"] + ["y:" + f for f in (self.frames or [])[1:]]

    theta = property(lambda self: self.models["theta"])
    x = property(lambda self: self.models["x"])
    y = property(lambda self: self.models["y"])

    @property
    def T(self) -> int:
        """Number of time steps."""
        return len(self.t)

    @property
    def robot(self) -> dict | None:
        """The recorded identity of the robot the skill was learned for (``Robot.identity()``), or None."""
        return self._robot

    def check_robot(self, robot) -> None:
        """Raise a ValueError unless ``robot`` is the robot the skill was learned for (its recorded
        identity; for a skill without one, its joint and hand counts). The robot object last accepted
        is remembered (a robot's identity is fixed when it is made), so a loop of reproductions
        checks it once."""
        if self._accepted_robot is robot:
            return
        check_same_robot("the skill was", self.robot, self.models["theta"].d, self.n_hands, robot, self.n_x)
        self._accepted_robot = robot

    def reference(self, name: str) -> Reference:
        """The generalised trajectory of ``name`` ("theta", "x" or "y") at the skill's T steps (cached)."""
        if name not in self._references:
            self._references[name] = self.models[name].reference(self.t, covariance=self.settings.get("covariance", "total"))
        return self._references[name]

    def references(self) -> dict:
        """name → (:meth:`reference`, the variable's PCA) of θ, x and the hands seen from every frame
        (:attr:`frame_models`): what the controller's targets are made of
        (:func:`pbdqp.control.metric.targets_of`)."""
        return {name: (self.reference(name), self.models[name].pca) for name in ["theta", "x", *self.frame_models]}

    def hands(self, t=None) -> np.ndarray:
        """P(h = 1 | t) per hand, (T, n_hands) (at the skill's own times: computed once)."""
        if t is None:
            if self._hand_proba is None:
                self._hand_proba = self.hands(self.t)
            return self._hand_proba.copy()
        t = np.asarray(t, dtype=float)
        if self.h is None:
            return np.tile(self.h_constant, (len(t), 1))
        return self.h.predict_proba(t)

    def hand_commands(self, min_run: int = HAND_MIN_RUN) -> np.ndarray:
        """The open (0) / close (1) commands per hand, (T, n_hands): P(h = 1 | t) > 0.5, with any run
        of fewer than ``min_run`` steps between two switches merged into the state around it (a
        probability that wavers about 0.5 while both hands close would make a gripper chatter)."""
        key = ("commands", min_run)
        if key in self._references:
            return self._references[key].copy()
        h = (self.hands() > 0.5).astype(float)
        for k in range(h.shape[1]):
            col = h[:, k]
            changes = np.flatnonzero(np.diff(col)) + 1  # first step of each new run
            bounds = np.concatenate([[0], changes, [len(col)]])
            for a, b in zip(bounds[1:-2], bounds[2:-1]):  # inner runs only: the first and last stay
                if b - a < min_run:
                    col[a:b] = col[a - 1]
        self._references[key] = h
        return h.copy()

    def table(self) -> list[tuple]:
        """The paper's Table II: rows (variable, n, T, d − 1, D − 1, K)."""
        rows = [(name, m.n, m.T, m.d, m.n_latent, m.n_components) for name, m in self.models.items()]
        n_hands = len(self.h_constant) if self.h is None else self.h.p.shape[1]
        K = 0 if self.h is None else self.h.n_components
        n = rows[0][1]
        rows.append(("h", n, self.T, n_hands, n_hands, K))
        return rows

    # -------------------------------------------------------------- files
    def save(self, path):
        """Save as one ``.npz`` (arrays and a JSON metadata string; no pickle), atomically."""
        arrays = {"t": self.t}
        meta = {"kind": "Skill", "version": FORMAT_VERSION, "settings": self.settings, "models": {}}
        if self.robot:
            meta["robot"] = self.robot
        if self.frames is not None:
            meta["frames"] = self.frames
            arrays["object_offsets"] = self.object_offsets
        for name, m in self.models.items():
            arrays.update(m.arrays(name + "/"))
            meta["models"][name] = m.meta()
        if self.h is not None:
            arrays.update(self.h.arrays("h/"))
        else:
            arrays["h/constant"] = self.h_constant
        meta["h_bic_scores"] = {str(k): v for k, v in self.h_bic_scores.items()}
        if self.demos is not None:
            for k in ("t", "theta", "x", "h", "objects"):
                arrays["demos/" + k] = getattr(self.demos, k)
            arrays.update({"demos/frames/" + name: T for name, T in self.demos.frames.items()})
            meta["demos_meta"] = self.demos.meta
        return save_npz(path, arrays, meta)

    @classmethod
    def load(cls, path) -> "Skill":
        """Load a skill written by :meth:`save`."""
        arrays, meta = load_npz(path, "Skill", FORMAT_VERSION)
        try:
            models = {name: TrajectoryModel.from_arrays(arrays, name + "/", m) for name, m in meta["models"].items()}
            if "h/constant" in arrays:
                h_model, h_constant = None, arrays["h/constant"]
            else:
                h_model = TimedBMM(arrays["h/priors"], arrays["h/t_means"], arrays["h/t_vars"], arrays["h/p"])
                h_constant = None
            demos = None
            if "demos/t" in arrays:
                frames = {k.removeprefix("demos/frames/"): v for k, v in arrays.items() if k.startswith("demos/frames/")}
                demos = DemoSet(**{k: arrays["demos/" + k] for k in ("t", "theta", "x", "h", "objects")},
                                meta=meta.get("demos_meta", {}), frames=frames)
        except KeyError as exc:
            raise ValueError(f"{path} is missing the entry {exc} of a Skill file") from None
        return cls(arrays["t"], models, h_model, {int(k): v for k, v in meta["h_bic_scores"].items()}, h_constant, demos, meta["settings"],
                   robot=meta.get("robot"), frames=meta.get("frames"), object_offsets=arrays.get("object_offsets"))


#: Default of ``learn(length=...)``: the most hand motion (metres, RMS) the PCA of x and y may drop.
#: 3 mm, below the 1 cm a moment is judged with: what the PCA drops no task weighs, and the end of a
#: reach can lie off in it. Measured on the generated scenes (benchmarks/generalisation.py, seeds
#: 5000–5009 held out, 300 inside positions per robot): with 1 cm the default controller met grasp
#: and goal at 87.7 % of the Panda's, 94.0 % of the UR5's, 96.7 % of Baxter's, 97.0 % of HOAP-2's
#: (reaches of wide posture spread ending 14–21 mm off along the dropped direction of y); with 3 mm,
#: 100 % on every robot (outside the spread 56.7–92.7 % → 95.3–100 %).
PCA_LENGTH = 0.003
#: Default of ``learn(angle=...)``: the most joint motion (radians, RMS) the PCA of θ may drop.
PCA_ANGLE = 0.02


def learn(demos: DemoSet, variance: float = 0.98, max_components: int = 10, align: bool = True, seed: int = 0,
          reg: float = 1e-6, covariance: str = "total", window=0.1, slope: int = 1, length: float | None = PCA_LENGTH,
          angle: float | None = PCA_ANGLE) -> Skill:
    """Learn a skill from demonstrations: (DTW alignment), PCA, GMM by BIC per variable, BMM for h.

    Demonstrations with task frames that call for it (:attr:`DemoSet.task_parameterized`: a frame
    besides the object's, or an object that turns) give a task-parameterized skill: the paper's y
    is replaced by the hands seen from each frame, each with its own PCA and GMM (as the paper has
    one per variable set); otherwise the paper's skill, unchanged.

    Parameters
    ----------
    demos : DemoSet
    variance : PCA variance fraction kept (0.98 in the paper)
    max_components : largest K tried by BIC (10 in the paper)
    align : align the demonstrations with DTW first (IV-D)
    seed : seeds every k-means initialisation
    reg : covariance floor, relative: reg × the variance of each column of [t, ξ] is added to the
        diagonal of each Gaussian
    covariance : GMR output covariance: "total" (default; the law of total variance, Σ β_k(Σ̂_k +
        ξ̂_kξ̂_kᵀ) − ξ̂ξ̂ᵀ) or "beta2" (the paper's Σ β_k² Σ̂_k). See README, "Decisions": on
        demonstrations where BIC picks many components the β² rule underestimates the spread of the
        demonstrations by orders of magnitude (the demonstrations' own H is 10³× its expectation D).
    window, slope : DTW adjustment window and slope constraint
    length : metres; the PCA of the hand paths x and the hand–object vectors y keeps, beyond
        ``variance``, the components needed for the dropped part to be at most ``length`` RMS (see
        :meth:`PCA.fit`; None: the variance rule alone, the paper's).
    angle : radians; the same floor for the PCA of θ (joint motion dropped at most ``angle`` RMS;
        None: the variance rule alone). ``length=None, angle=None`` is the paper's PCA.

    Returns
    -------
    Skill
    """
    if not isinstance(demos, DemoSet):
        raise ValueError(f"learn needs a DemoSet, got {type(demos).__name__}")
    if align:
        demos = align_demos(demos, window=window, slope=slope, variance=variance)
    t = demos.t
    models = {name: TrajectoryModel.fit(t, X, variance=variance, max_components=max_components, seed=seed, reg=reg,
                                        length=angle if name == "theta" else length)
              for name, X in demos.variables().items()}
    tt = np.tile(t, demos.n)
    H = demos.h.reshape(-1, demos.n_hands)
    h_model, h_scores, h_constant = None, {}, None
    if np.all(H == H[0]):
        h_constant = H[0].copy()
    else:
        h_model, h_scores = select_by_bic(TimedBMM.fit, (tt, H), max_components=max_components, seed=seed)
    settings = {"variance": variance, "max_components": max_components, "align": align, "seed": seed,
                "reg": reg, "covariance": covariance, "length": length, "angle": angle}
    if demos.task_parameterized:
        return Skill(t, models, h_model, h_scores, h_constant, demos, settings, frames=demos.frame_names,
                     object_offsets=demos.object_offsets())
    return Skill(t, models, h_model, h_scores, h_constant, demos, settings)

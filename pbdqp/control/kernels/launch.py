"""The compiled rollout called from Python: B contexts × T steps of the controller in one call,
serially (one context: no parallel launch, no waiting for a second core under load) or spread over
the cores.

A batch is spread over the cores by threads, each running the one serial kernel
(:func:`pbdqp.control.kernels.rollout.rollout_serial`) on its share of the contexts with the GIL
released (``nogil``). A ``parallel=True`` (prange) twin of the same loop would be a second compiled
kernel: numba inlines the whole step into its parallel body and optimises it again, which took
about five minutes on a 2-core machine at an installation's first batch (measured in the test
suite's workers); the threads need nothing compiled beyond the serial kernel that every single
reproduction already uses.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import contextlib
import threading

import numpy as np

from ...errors import InfeasibleStepError, NotPositiveDefiniteError
from ...kinematics import compiled
from ...kinematics.compiled import kernel_array
from ...qp.solvers.active_set import NOT_PD, STATUS
from .cache_lock import compiling
from .phase import new_wait
from .rows import no_constraints
from ...qp.compiled_step import NO_FRAMES
from ...util.derived import derived_of

if compiled.available():
    from .metric import posture_metric
    from .rollout import rollout_serial


def available() -> bool:
    """Whether the compiled kernel can be used (numba imports)."""
    return compiled.available()


def compiled_yet() -> bool:
    """Whether the rollout kernel is compiled or loaded in this process (False: the next call
    loads it from numba's cache or, on an installation's first run, compiles it)."""
    return available() and bool(rollout_serial.overloads)  # .signatures builds a list: 80 µs per call once compiled


def cached_on_disk() -> bool:
    """Whether numba's cache holds the rollout kernel compiled from its current source (the next
    call loads it in a second instead of compiling it). Read from numba's cache index; False
    when that cannot be told (the notice is then said)."""
    if not available():
        return False
    try:
        return bool(rollout_serial._cache._cache_file._load_index())
    except Exception:  # numba's cache layout is not public: when it cannot be read, say the notice
        return False


#: The context of a call once the kernel is compiled or loaded (no lock to take; reusable).
NO_LOCK = contextlib.nullcontext()

_POOL: list = []  # the threads a batch is spread over, started at the first batch
_POOL_LOCK = threading.Lock()


def threads() -> int:
    """The threads a batch is spread over: numba's thread count (``NUMBA_NUM_THREADS``, by default
    the cores this process may run on)."""
    import numba
    return max(1, int(numba.config.NUMBA_NUM_THREADS))


def _pool() -> ThreadPoolExecutor:
    with _POOL_LOCK:
        if not _POOL:
            _POOL.append(ThreadPoolExecutor(threads(), thread_name_prefix="pbdqp-rollout"))
        return _POOL[0]


def chunks(B: int, workers: int) -> list[slice]:
    """The contexts 0 … B − 1 in contiguous slices for ``workers`` threads: four per thread (an idle
    thread takes the next, so a slow context does not leave the other threads waiting), none empty."""
    bounds = np.linspace(0, B, min(B, 4 * workers) + 1).round().astype(int)
    return [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


#: The pace of the clock (:mod:`pbdqp.control.phase`): a gain < 0, the rate 1 at every step.
CLOCK = (-1.0, np.zeros((1, 0, 3)), np.ones((1, 0)), np.zeros(0, dtype=np.int64))


def rollout_contexts(tg, weights, tree, start, O, parallel: bool | None = None, constraints=None, Odot=None, index=None,
                     pace=CLOCK, n_steps: int | None = None, arrays: tuple | None = None, metric: bool = True):
    """θ (B, N, n), x (B, N, 3h), y (B, N, 3h · P) (the hands seen from the frames' origins, x − o
    for each frame in the world's axes: eq. 1's y for the paper's skill), H (B, N), active rows (B, N − 1),
    solver iterations (B, N − 1), the phase (B, N) (skill steps) and the number of postures of each context (B,) of the rollout of the
    contexts O (B, 3h): the analytic step, or with ``constraints`` (the arrays of
    :func:`constraint_arrays`) the dual active-set QP of every step. On the clock (``pace``
    :data:`CLOCK`) N = T and the phase is 0 … T − 1; with a phase's ``pace``
    (:func:`pbdqp.control.phase.pace`) at most ``n_steps`` steps (N = n_steps + 1), each context
    ending where its phase reaches T − 1 (its rows after that are left unwritten).

    Parameters
    ----------
    tg : Targets of the skill; weights : StepWeights (its decision space gives S)
    tree : KinematicTree of the robot; start : (n,) posture at t_0, radians
    O : (B, 3 n_hands · P) the frames' origins for each hand, metres (P = 1: the object's
        position per hand); tg is posed in the frames' rotations (:meth:`Targets.posed`)
    parallel : spread the contexts over the cores, by threads running the serial kernel (default:
        when B > 1; :func:`threads` of them)
    Odot : (B, 3 n_hands · P) the origins' motion per step ȯ, metres (default 0, as in the paper)
    index : (B,) the contexts' numbers in error messages (default 0 … B − 1)
    arrays : the tree's and the skill's kernel arrays, ``(tree.arrays(), *skill_arrays(tg, weights))``, when
        already made (:attr:`pbdqp.control.plan.RolloutPlan.kernel_arrays`)
    metric : False leaves H out (its array unwritten): the caller computes it when it is needed
        (:func:`postures_metric`, the same arithmetic)

    Raises
    ------
    NotPositiveDefiniteError
        A step matrix was not positive definite; the message names the context and the step.
    InfeasibleStepError
        A step's constraints could not all be met (or the QP hit its iteration limit); the message
        names the context and the step.
    """
    O = kernel_array(O, float)
    Odot = np.zeros(O.shape) if Odot is None else kernel_array(np.broadcast_to(Odot, O.shape), float)
    B, T, n, nh3 = O.shape[0], tg.T, len(start), tg.A["x"].shape[0]
    if constraints is None:  # no rows: the analytic step
        constraints = no_constraints(n, nh3, weights.S.shape[1], T - 1)
    N = (T - 1 if n_steps is None else int(n_steps)) + 1
    theta, X, Y, H, phases = np.empty((B, N, n)), np.empty((B, N, nh3)), np.empty((B, N, O.shape[1])), np.empty((B, N)), np.empty((B, N))
    failed, codes, lengths = np.empty(B, dtype=np.int64), np.zeros(B, dtype=np.int64), np.zeros(B, dtype=np.int64)
    failed[:] = -1  # (np.full is a Python function: a microsecond more)
    n_active, iters = np.zeros((B, N - 1), dtype=np.int64), np.zeros((B, N - 1), dtype=np.int64)
    args = (0.0, 1.0, N - 1, True, bool(metric), kernel_array(start, float), np.zeros((2, n)))
    shared = (*((tree.arrays(), *skill_arrays(tg, weights)) if arrays is None else arrays), constraints, pace)
    wait = new_wait(B)  # the phase's wait per context (pbdqp.control.kernels.phase.waited_rate): none yet
    outputs = (theta, X, Y, H, phases, lengths, failed, codes, n_active, iters)

    def run(b: slice) -> None:  # the contexts b: their rows of the inputs and outputs (C-contiguous views)
        rollout_serial(*args, O[b], Odot[b], *shared, wait[b], *(a[b] for a in outputs))

    workers = threads() if (B > 1 if parallel is None else parallel) else 1
    with NO_LOCK if rollout_serial.overloads else compiling():  # a first call: one process compiles, others load its cache
        if workers > 1 and B > 1:
            list(_pool().map(run, chunks(B, workers)))  # list(): a failed thread's error is raised here
        else:
            rollout_serial(*args, O, Odot, *shared, wait, *outputs)  # every context on this thread: the arrays themselves
    if (failed[0] if B == 1 else failed.max()) >= 0:
        b = int(np.argmax(failed >= 0))
        raise failure(f"context {b if index is None else int(index[b])}, step {int(failed[b])} of {T - 1}", int(codes[b]))
    return theta, X, Y, H, n_active, iters, phases, lengths


def postures_metric(arrays: tuple, theta, X, origins, phases) -> np.ndarray:
    """H (N,) of eq. 12 at the N postures θ (N, n) of a rollout, their hands x (N, n_x) and phases
    (N,) (skill steps), for the frames' origins (n_y,) metres: what :func:`rollout_contexts` writes
    with ``metric`` (the same compiled arithmetic, :func:`pbdqp.control.kernels.metric.step_metric`),
    computed after it. ``arrays``: the rollout's kernel arrays, ``(tree.arrays(), *skill_arrays(tg,
    weights))``."""
    A_th, m_th, A_x, m_x, A_y, m_y, _, xi_th, xi_x, xi_y, W_th, W_x, W_y = arrays[1:14]
    H = np.empty(len(theta))
    posture_metric(kernel_array(theta, float), kernel_array(X, float), kernel_array(origins, float), kernel_array(phases, float),
                   A_th, m_th, A_x, m_x, A_y, m_y, xi_th, xi_x, xi_y, W_th, W_x, W_y, H)
    return H


def skill_arrays(tg, weights):
    """The kernel's arguments from the skill: latent bases and means, S, ξ̂ and W per step (of the
    metric H), and the step weights (P_const, WM_θ, R_hand A^xᵀ, A^zᵀW^y, W^x: the controller's, which
    may differ from H's, :mod:`pbdqp.control.agreement`); then the ξ̂ the step tracks (the
    weights', :class:`pbdqp.qp.lagrange.StepWeights`); then the weights' ``homing`` w Nᵀ (n_u, n), or
    (0, n) in the latent space; last, the extra frame tasks' (tree, spec), none
    (:data:`pbdqp.qp.compiled_step.NO_FRAMES`: :func:`with_extra_tasks` adds them). Made once per
    targets and weights, kept with the weights."""
    cache = derived_of(weights).setdefault("_kernel_arrays", {})
    if id(tg) not in cache or cache[id(tg)][0] is not tg:
        arrays = (tg.xi_hat["theta"], tg.xi_hat["x"], tg.xi_hat["y"], tg.W["theta"], tg.W["x"], tg.W["y"],
                  weights.P_const, weights.WM_theta, weights.RA_hand, weights.AzW_y, weights.W_x,
                  weights.xi_hat["theta"], weights.xi_hat["x"], weights.xi_hat["y"],
                  np.zeros((0, len(tg.mean["theta"]))) if weights.homing is None else weights.homing)
        cache[id(tg)] = (tg, tuple(kernel_array(a, float) for a in (tg.A["theta"], tg.mean["theta"], tg.A["x"], tg.mean["x"], tg.A["y"],
                                                                     tg.mean["y"], weights.S, *arrays)) + (NO_FRAMES,))
    return cache[id(tg)][1]


#: where θ̄ (the kernel's m_th), the step weights' P_const, the homing and the frames sit in :func:`skill_arrays`
MEAN_AT, P_CONST_AT, HOMING_AT, FRAMES_AT = 1, 13, 21, 22


def with_extra_tasks(arrays: tuple, extras, offset: int = 1) -> tuple:
    """The rollout's kernel arrays ``arrays`` (:attr:`pbdqp.control.plan.RolloutPlan.kernel_arrays`)
    with extra tasks beside the learned ones, ``extras`` = (terms, frames) of
    :func:`pbdqp.qp.compiled_step.compiled_extras`: the constant tasks' terms (P, k, K) of
    :func:`pbdqp.qp.lagrange.constant_terms` added — P_const + P at every step, and b + k − K θ
    folded into the homing's b + H (θ̄ − θ) as b + (H + K)(θ̄ − θ) + (k − K θ̄), its constant the
    homing's last column ((n_u, n + 1); in the latent space, where there is no homing, H = 0) — and
    the frame tasks' (tree, spec) in the frames' place. ``offset``: where the skill's arrays start
    in ``arrays`` (1: after the tree's; 0: :func:`skill_arrays` itself). New arrays; ``arrays`` is
    left as it is."""
    terms, frames = extras
    out = list(arrays)
    if terms is not None:
        P, k, K = terms
        homing, mean = arrays[offset + HOMING_AT], arrays[offset + MEAN_AT]
        n_u, n = K.shape
        H = homing if homing.shape[0] else np.zeros((n_u, n))
        out[offset + P_CONST_AT] = kernel_array(arrays[offset + P_CONST_AT] + P[None], float)
        out[offset + HOMING_AT] = kernel_array(np.hstack([H + K, (k - K @ mean)[:, None]]), float)
    if frames is not None:
        out[offset + FRAMES_AT] = frames
    return tuple(out)


def failure(where: str, code: int) -> Exception:
    """The error of a failed compiled step ``code`` at ``where``."""
    if code == NOT_PD:
        return NotPositiveDefiniteError(f"{where}: the step matrix W^θ + JᵀW^xJ + (A^zJ)ᵀW^y(A^zJ) is not positive definite")
    return InfeasibleStepError(f"{where}: the constraints cannot all be met ({STATUS[code]})")

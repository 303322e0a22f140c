"""Step problems as files: qpsolvers' own ``.npz`` (``Problem.save`` / ``Problem.load``) and a
qpbenchmark test set beside them, so that ``python pbdqp_steps.py run`` runs the very problems
``pbdqp solvers`` compared, with qpbenchmark itself; and any folder of such files read back for
the same comparison (``pbdqp solvers --problems DIR``).

A folder written by :func:`write_problems`::

    DIR/problems/<set>__<k>.npz     every problem (qpsolvers.Problem.save)
    DIR/pbdqp_steps.py              the qpbenchmark test set (class PbdqpSteps) reading them;
                                    ``python pbdqp_steps.py run`` writes DIR/results/qpbenchmark.csv

A problem read back has no reference step of its own: :func:`read_problems` takes daqp's solution
(an exact dual active-set method) as the reference u*, and says so.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import qpsolvers

from ..qp.solvers import Solver, SolverError, scaled_cost
from ..qp.solvers.base import dense_problem
from ..util.files import atomic_write, write_text

#: The qpbenchmark test set written beside the problems (its class name is qpbenchmark's rule:
#: the file name in title case without underscores).
TEST_SET = '''"""pbdqp's step problems as a qpbenchmark test set (written by pbdqp solvers).

Run: python pbdqp_steps.py run --author NAME   (or qpbenchmark pbdqp_steps.py --results-path results/qpbenchmark.csv run;
qpbenchmark: pip install "pbdqp[bench]"); the results go to results/qpbenchmark.csv.
"""

import os

import qpsolvers
from qpbenchmark.problem import Problem
from qpbenchmark.test_set import TestSet


class PbdqpSteps(TestSet):
    """Every problem of ./problems, in the order of its file names."""

    @property
    def description(self) -> str:
        return "Step problems of pbdqp's controller (the joint-space QP of one step, the robot's limits)."

    @property
    def title(self) -> str:
        return "pbdqp step problems"

    @property
    def sparse_only(self) -> bool:
        return False

    def __iter__(self):
        folder = os.path.join(os.path.dirname(os.path.abspath(__file__)), "problems")
        for name in sorted(os.listdir(folder)):
            if name.endswith(".npz"):
                yield Problem.from_qpsolvers(qpsolvers.Problem.load(os.path.join(folder, name)), name[:-4])


if __name__ == "__main__":
    from qpbenchmark.benchmark import main

    here = os.path.dirname(os.path.abspath(__file__))
    os.makedirs(os.path.join(here, "results"), exist_ok=True)
    main(test_set_path=os.path.abspath(__file__), results_path=os.path.join(here, "results", "qpbenchmark.csv"))
'''


class ProblemSet(list):
    """A list of (state, problem, u*) read from files (:func:`read_problems`): ``names`` the files'
    stems (each problem's name in results.csv, as qpbenchmark names it), ``files`` their paths."""

    def __init__(self, steps, names, files):
        super().__init__(steps)
        self.names, self.files = list(names), [Path(f) for f in files]


def problem_name(task: str, k: int) -> str:
    """The file stem of problem k (1-based) of set ``task``: sortable, one folder for every set."""
    return f"{task}__{k:04d}"


def problem_names(task: str, steps) -> list[str]:
    """Every problem's name in set ``task``: a :class:`ProblemSet`'s own (its files' stems), else
    :func:`problem_name` (the stems :func:`write_problems` gives them)."""
    names = getattr(steps, "names", None)
    return list(names) if names is not None else [problem_name(task, k) for k in range(1, len(steps) + 1)]


def write_problems(problem_sets: dict, folder) -> list[Path]:
    """Write every problem of ``problem_sets`` (name → [(state, problem, u*)], :func:`step_problems`)
    as ``folder/problems/<name>.npz`` (qpsolvers' ``Problem.save``; names from :func:`problem_names`)
    and the qpbenchmark test set ``folder/pbdqp_steps.py``; returns the problem files. The folder
    then holds these problems only: ``.npz`` files an earlier run left in ``folder/problems`` are
    removed first. A problem the controller built is written as pbdqp's
    :class:`~pbdqp.qp.Solver` hands it to a backend: the cost divided by its largest diagonal entry
    (the minimiser is the same; the learned weights span eight orders of magnitude, and absolute
    residual tolerances such as qpbenchmark's then mean the same on every problem). A problem with
    sparse matrices (a whole-horizon QP) is written in Problem.save's own arrays, dense, compressed
    (``np.savez_compressed``: Problem.load reads it; Problem.save would not write a sparse G). A
    problem read from a file (a :class:`ProblemSet`) is copied as it is, under its own name (its
    results then join qpbenchmark's on the same files); one already in ``folder/problems`` is kept."""
    folder = Path(folder)
    where = folder / "problems"
    where.mkdir(parents=True, exist_ok=True)
    keep = {f.resolve() for steps in problem_sets.values() for f in getattr(steps, "files", ())}
    for stale in where.glob("*.npz"):
        if stale.resolve() not in keep:
            stale.unlink()
    written = []
    for task, steps in problem_sets.items():
        sources = getattr(steps, "files", None)
        for k, ((_, problem, _), name) in enumerate(zip(steps, problem_names(task, steps))):
            path = where / f"{name}.npz"
            if sources is not None:
                if sources[k].resolve() != path.resolve():
                    with atomic_write(path, binary=True) as fh:
                        fh.write(sources[k].read_bytes())
                written.append(path)
                continue
            scaled, _ = scaled_cost(problem)  # as pbdqp's Solver hands it to a backend
            plain = qpsolvers.Problem(scaled.P, scaled.q, scaled.G, scaled.h, scaled.A, scaled.b, scaled.lb, scaled.ub)
            full = dense_problem(plain)
            with atomic_write(path, binary=True) as fh:
                if full is plain:
                    plain.save(fh)  # a plain qpsolvers.Problem: the step problem's row names are not saved
                else:  # a whole-horizon QP: Problem.save's arrays, dense and compressed
                    np.savez_compressed(fh, **{k: np.array(getattr(full, k)) for k in ("P", "q", "G", "h", "A", "b", "lb", "ub")})
            written.append(path)
    write_text(folder / "pbdqp_steps.py", TEST_SET)
    return written


def read_problems(folder, reference: str = "daqp") -> dict:
    """The ``.npz`` problems of ``folder`` (qpsolvers' format; ``folder/problems`` when it has one)
    as one set named after the folder: a :class:`ProblemSet` of (None, problem, u*) in file-name
    order, each named by its file's stem, u* the ``reference`` backend's solution (default daqp). A
    ValueError names a folder without problems, a file that is not a qpsolvers problem, or one the
    reference cannot solve."""
    folder = Path(folder)
    where = folder / "problems" if (folder / "problems").is_dir() else folder
    files = sorted(where.glob("*.npz"))
    if not files:
        raise ValueError(f"no .npz problems in {where}")
    steps = []
    for path in files:
        try:
            problem = qpsolvers.Problem.load(str(path))
        except (KeyError, ValueError, OSError) as exc:
            raise ValueError(f"{path} is not a qpsolvers problem (Problem.save): {exc}") from None
        problem = qpsolvers.Problem(problem.P, problem.q, *(None if v is None or np.asarray(v).ndim == 0 else v
                                                             for v in (problem.G, problem.h, problem.A, problem.b,
                                                                       problem.lb, problem.ub)))
        try:
            u = Solver(reference).solve(problem).u
        except SolverError as exc:
            raise ValueError(f"{path}: the reference {reference} solves it not: {exc}") from None
        steps.append((None, problem, u))
    name = where.parent.name if where.name == "problems" else where.name
    return {name: ProblemSet(steps, [f.stem for f in files], files)}

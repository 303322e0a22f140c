"""Benchmarks a user runs on their own problems: every QP backend on the step problems pbdqp's
controller builds (:mod:`pbdqp.benchmarking.qp_backends`, ``pbdqp solvers``), and those problems as
qpsolvers files with a qpbenchmark test set beside them (:mod:`pbdqp.benchmarking.problem_files`)."""

from .problem_files import read_problems, write_problems
from .qp_backends import (Comparison, away_start, check_solvers, compare_solvers, crossing_half_space, horizon_problems,
                          shifted_geometric_mean, step_problems, uninstalled_backends)

__all__ = ["Comparison", "away_start", "check_solvers", "compare_solvers", "crossing_half_space", "horizon_problems",
           "read_problems", "shifted_geometric_mean", "step_problems", "uninstalled_backends", "write_problems"]

"""The shipped tasks learned once per test process, shared by every test that reads them.

Learning is deterministic (``learn(..., seed=0)``), and the tests only read a skill (what they
cache on it, its targets and weights, is what every reproduction caches on it in a user's process
too), so one learning per task serves them all instead of one per test module.
"""

from functools import cache

from pbdqp import learn
from pbdqp.scenes import load


@cache
def learned(name: str):
    """(task, skill): the shipped task ``name`` (:func:`pbdqp.scenes.load`) and its skill learned
    from its demonstrations with the defaults."""
    task = load(name)
    return task, learn(task.demos)

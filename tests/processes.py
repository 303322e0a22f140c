"""Subprocesses of the tests run the same pbdqp as the tests themselves (the checkout's, or the
installed one's): one copy, one numba cache, compiled once per run instead of once per copy."""

import os
from pathlib import Path

import pbdqp


def python_env() -> dict:
    """os.environ with PYTHONPATH leading to the folder that holds the pbdqp being tested."""
    env = dict(os.environ)
    root = str(Path(pbdqp.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env

"""``pbdqp compile`` and the engine of a run while the compiled kernel is not in numba's cache yet."""

from __future__ import annotations

import os
import sys
import time
import warnings

from .common import CLIError, say_kernel


def run_engine() -> str:
    """The engine of ``pbdqp run``'s reproductions: "auto" (the compiled kernel: in this process
    already, or in numba's cache), or, on an installation's first run, "python" (the same step in
    numpy, tested equal to the kernel to 1e-9) while ``pbdqp compile`` compiles the kernel into
    numba's cache in a background process, so that this run does not wait the 20–40 s of the compile
    and the runs after it load the kernel. Where no process can be started in the background (not
    POSIX), the kernel is compiled here, as said."""
    from ..control import kernels
    from ..control.kernels.cache_lock import busy
    if not kernels.available() or kernels.compiled_yet() or kernels.cached_on_disk():
        return "auto"
    if busy() or _compile_in_background():
        print("the compiled kernel is not in numba's cache yet (an installation's first run): this run steps in numpy "
              "(the same arithmetic) while `pbdqp compile` compiles the kernel in the background for the runs after it "
              "(~30 s)", file=sys.stderr, flush=True)
        return "python"
    say_kernel()
    return "auto"


def _compile_in_background() -> bool:
    """Start ``pbdqp compile`` as a process of its own session (it outlives this one; its output
    discarded): whether it was started."""
    import subprocess
    if os.name != "posix":
        return False
    try:
        subprocess.Popen([sys.executable, "-m", "pbdqp", "compile"], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True, close_fds=True)
    except OSError:
        return False
    return True


def cmd_compile(args):
    """pbdqp compile: the rollout kernel and the judging kernels compiled into numba's cache now, by
    reproducing the shipped chess task once (an installation's first run would compile them
    otherwise); while another process compiles them, wait for it."""
    from .. import learn, reproduce, scenes
    from ..control import kernels
    from ..control.kernels.cache_lock import busy, compiling
    from ..scenes.folders import grasp_points, scene_robot
    if not kernels.available():
        raise CLIError("numba does not import: there is nothing to compile (every step runs in numpy)")
    if kernels.cached_on_disk():
        print("the rollout kernel is in numba's cache already")
        return
    if busy():
        print("another process is compiling the rollout kernel: waiting for it", flush=True)
        with compiling():
            pass
        if kernels.cached_on_disk():
            print("the rollout kernel is in numba's cache now (compiled by the other process)")
            return
    start = time.perf_counter()
    task = scenes.load("chess")
    robot = scene_robot(task.scene, task.path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rep = reproduce(learn(task.demos), robot, grasp_points(task.scene, task.scene["object"]["position"], robot))
        rep.H  # its metric's kernel too (H is computed at its first read)
    print(f"compiled the rollout kernel into numba's cache in {time.perf_counter() - start:.1f} s")

"""The `pbdqp` command line: import, teach, run, map, view (also `python -m pbdqp`)."""

from __future__ import annotations

import argparse
import sys

from .benchmarking.qp_backends import TIME_LIMIT
from .commands.common import CLIError
from .commands.evaluate import cmd_evaluate
from .commands.kernel import cmd_compile
from .commands.maps import cmd_map, cmd_view
from .commands.recorded import cmd_import, cmd_teach
from .commands.run import cmd_run
from .commands.solvers import cmd_solvers
from .control.prepared import DEFAULT_SPACE
from .errors import PbdqpError


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error said in one line (``pbdqp <command> --help`` gives the usage)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _space_option(p, what: str) -> None:
    """--space: the controller's decision space, latent or joint (default DEFAULT_SPACE)."""
    p.add_argument("--space", choices=("latent", "joint"), default=DEFAULT_SPACE, help=f"{what} (default: {DEFAULT_SPACE})")


def _task_options(p, robot_help: str) -> None:
    """--tasks and --robot of a command that reads a task folder."""
    p.add_argument("--tasks", metavar="DIR", help="folder of task folders (default: the shipped tasks/)")
    p.add_argument("--robot", metavar="URDF", help=robot_help)


def _output_options(p) -> None:
    """--out and --force of a command that writes OUT/TASK/."""
    p.add_argument("--out", default="out", help="output folder (default ./out); results go to OUT/TASK/")
    p.add_argument("--force", action="store_true", help="overwrite OUT/TASK even if it holds another task's results")


def build_parser() -> argparse.ArgumentParser:
    from .qp.solvers import available_solvers
    from .recordings import cleaning

    parser = _Parser(prog="pbdqp", description="Robot programming by demonstration with a QP controller weighted by learned "
                                               "inverse covariances (Calinon, Guenter & Billard 2007).")
    sub = parser.add_subparsers(dest="command", required=True)
    robot_help = "URDF file (or package:// URI) replacing the scene's robot file; the scene's joints, hands and rest are kept"
    p = sub.add_parser("import", help="import recorded demonstrations (ROS bags, MCAP, CSV) as a task",
                       description="import recorded demonstrations (ROS 1 bags, ROS 2 bag folders, .mcap, .csv) as a task "
                                   "folder TASKS/NAME (demos.npz and scene.toml)")
    p.add_argument("name", help="the task's name")
    p.add_argument("files", nargs="+", metavar="FILE", help="recordings, or folders of recordings")
    p.add_argument("--robot", metavar="URDF", required=True, help="the robot's URDF file or package:// URI")
    p.add_argument("--hands", metavar="FRAME[,FRAME...]", required=True, help="the controlled hand frames")
    p.add_argument("--joints", metavar="J1,J2,...", help="the joints of θ in order (default: every movable joint of the URDF)")
    p.add_argument("--package-dir", action="append", metavar="DIR", help="a folder that package:// URIs resolve against")
    p.add_argument("--topic", help="the sensor_msgs/JointState topic (default: the recording's only one)")
    p.add_argument("--object", nargs="+", default=["end"], metavar="SPEC",
                   help="the object of each demonstration: end (a reach: where the hand ends), start, a PoseStamped or "
                        "TransformStamped topic, a tf frame (tf:FRAME), or X Y Z in metres; one for all hands or one per hand")
    p.add_argument("--gripper", nargs="+", metavar="NAME[<|>THRESHOLD]",
                   help="one per hand: a std_msgs/Bool or Float64 topic, or a finger joint with a width threshold "
                        "(e.g. finger_joint1<0.03: closed below 3 cm); default: the hands never close")
    p.add_argument("--rename", nargs="+", metavar="OLD=NEW", help="recorded joint names that differ from the URDF's")
    p.add_argument("--drop", nargs="+", metavar="FILE", help="recordings to leave out (by file name)")
    p.add_argument("--tasks", metavar="DIR", default="tasks", help="where the task folder goes (default ./tasks)")
    p.add_argument("--steps", type=int, default=100, metavar="T", help="time steps per demonstration (default 100)")
    p.add_argument("--still", type=float, default=cleaning.STILL_DISTANCE, metavar="RAD",
                   help=f"a joint moving less than this is still (default {cleaning.STILL_DISTANCE} rad; the hands "
                        f"within {1e3 * cleaning.HAND_STILL:g} mm too)")
    p.add_argument("--margin", type=float, default=cleaning.MARGIN, metavar="S",
                   help=f"stillness kept at each end (default {cleaning.MARGIN} s)")
    p.add_argument("--no-trim", dest="trim", action="store_false", help="keep the still periods")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="processes reading the files (default 1; 2 pays for many ROS 2 sqlite3 bags)")
    p.add_argument("--force", action="store_true", help="overwrite TASKS/NAME if it holds a task")
    p.set_defaults(func=cmd_import)
    p = sub.add_parser("solvers", help="every QP backend on the controller's own step problems, cold and warm",
                       description="every QP backend on the step problems of the default controller (joint space, the "
                                   "robot's limits) on the given tasks, cold and warm, in the manner of qpbenchmark")
    p.add_argument("task", nargs="*", help="tasks (default: every taught task)")
    _task_options(p, robot_help)
    p.add_argument("--solvers", metavar="A,B,...", help="backends to compare (default: every installed one but analytic)")
    p.add_argument("--away", type=float, default=0.3, metavar="RAD",
                   help="start this far from the learned start in every joint, alternating signs (default 0.3: the limits bind)")
    _space_option(p, "the controller's decision space of the step problems")
    p.add_argument("--settings", metavar="A,B,...",
                   help="qpbenchmark's settings to run: default, high_accuracy, mid_accuracy, low_accuracy (default: default; "
                        "the others need qpbenchmark, the bench extra)")
    p.add_argument("--problems", metavar="DIR",
                   help="compare on the qpsolvers .npz problems of DIR (e.g. a folder this command wrote) instead of tasks")
    p.add_argument("--time-limit", type=float, default=TIME_LIMIT, metavar="S",
                   help=f"seconds a backend gets per problem before it counts as failed (default {TIME_LIMIT:g}; each backend "
                        "runs in a child process, so a stalled or crashing one does not stop the comparison)")
    p.add_argument("--out", default="out", help="output folder (default ./out); results go to OUT/solvers/")
    p.set_defaults(func=cmd_solvers)
    p = sub.add_parser("evaluate", help="cross-validate a task's skill on its own demonstrations (leave one out or K folds)",
                       description="for each fold: learn on the other demonstrations, reproduce from each held-out one's own "
                                   "start towards its own context, and compare with what it did")
    p.add_argument("task")
    _task_options(p, robot_help)
    p.add_argument("--folds", default="loo", metavar="loo|K", help="leave one out (default) or K contiguous folds")
    _output_options(p)
    p.set_defaults(func=cmd_evaluate)
    p = sub.add_parser("compile", help="compile the controller's kernel into numba's cache now (a first run does it otherwise)",
                       description="compile the rollout kernel (numba) into numba's cache by reproducing the shipped chess "
                                   "task once; an installation's first `pbdqp run` starts this in the background")
    p.set_defaults(func=cmd_compile)
    p = sub.add_parser("teach", help="regenerate a task's demonstrations with the synthetic kinesthetic teacher")
    p.add_argument("task")
    _task_options(p, robot_help)
    p.set_defaults(func=cmd_teach)
    for name, func, helptext in (("run", cmd_run, "learn a task, reproduce it at test positions, write results"),
                                 ("map", cmd_map, "the cost map of mean H over object positions"),
                                 ("view", cmd_view, "serve a meshcat playback of a reproduction")):
        p = sub.add_parser(name, help=helptext, description=helptext)
        p.add_argument("task")
        _task_options(p, robot_help)
        _space_option(p, "controller decision space")
        if name in ("run", "map"):
            p.add_argument("--yaw", type=float, metavar="A", help="the object's turn about the vertical, radians (tasks with task frames)")
            p.add_argument("--frame", nargs="+", action="append", metavar="NAME X Y Z [YAW]",
                           help="a task frame's pose (metres, radians), e.g. --frame goal 0.2 -0.08 -0.05; default its scene pose")
        if name == "run":
            p.add_argument("--object", nargs=3, type=float, metavar=("X", "Y", "Z"), help="one object position, metres")
            p.add_argument("--solver", default="auto", choices=["auto"] + available_solvers(),
                           help="controller backend (default auto: the compiled active-set QP with limits, the analytic step without)")
            p.add_argument("--no-limits", dest="limits", action="store_false",
                           help="do not keep the robot's joint, velocity and acceleration limits (the paper's unconstrained "
                                "controller; allows --solver analytic)")
            p.add_argument("--no-obstacles", dest="obstacles", action="store_false",
                           help="do not keep clear of the scene's [[obstacles]] (they are still drawn and the clearance reported)")
            if name == "run":
                p.add_argument("--slide", action="store_true",
                               help="slide along an obstacle that holds the reproduction back (a push of the blocked body "
                                    "along the obstacle's surface, the way round: pbdqp.qp.Collisions(slide=True)); a "
                                    "detour is planned only where the sliding motion is still blocked")
                p.add_argument("--no-detour", dest="detour", action="store_false",
                               help="where an obstacle blocks the reproduction, say so and stop there (default: plan a detour "
                                    "around it with OMPL and refine it under the learned cost, in the joint space whatever "
                                    "--space, the solver piqp; stderr and results.json say so)")
            p.add_argument("--no-phase", dest="phase", action="store_false",
                           help="run the skill on the paper's clock (default: paced by its phase, which waits while the hands "
                                "lag their aims, a far start or a binding limit; the delay in the table)")
        if name == "map":
            p.add_argument("--grid", type=int, default=40, help="grid points per side (default 40)")
        if name in ("run", "map"):
            _output_options(p)
        p.set_defaults(func=func)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.func(args)
    except (CLIError, PbdqpError, ValueError, TypeError, OSError, MemoryError) as exc:
        print(f"pbdqp: error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pbdqp: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Forward kinematics + Jacobian of HOAP-2: pbdqp.Robot beside raw pinocchio calls.

Run: python benchmarks/kinematics.py
"""

import numpy as np
import pinocchio as pin

from _common import table, timeit
from pbdqp import Robot


def main():
    robot = Robot.hoap2()
    rng = np.random.default_rng(0)
    theta = rng.uniform(robot.lower, robot.upper, 9)
    batch = rng.uniform(robot.lower, robot.upper, (10000, 9))
    model, data = robot.model, robot.model.createData()
    fids = [model.getFrameId(h) for h in robot.hand_names]

    def raw_pinocchio(th):
        q = robot.configuration(th)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        return [(data.oMf[f].translation, pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)) for f in fids]

    single_checked = timeit(lambda: robot.hands_and_jacobian(theta), repeat=7, number=2000)[0]
    single_hot = timeit(lambda: robot.hands_and_jacobian_unchecked(theta), repeat=7, number=2000)[0]
    single_raw = timeit(lambda: raw_pinocchio(theta), repeat=7, number=2000)[0]
    batch_ours = timeit(lambda: robot.hands_and_jacobian(batch), repeat=5)[0] / len(batch)
    batch_loop = timeit(lambda: [raw_pinocchio(b) for b in batch], repeat=3)[0] / len(batch)
    rows = [
        ("pbdqp Robot.hands_and_jacobian, one θ (validated)", single_checked * 1e6),
        ("pbdqp Robot.hands_and_jacobian_unchecked, one θ", single_hot * 1e6),
        ("raw pinocchio computeJointJacobians + 2 frames, one θ", single_raw * 1e6),
        ("pbdqp batched (numpy chain), per θ in a batch of 10 000", batch_ours * 1e6),
        ("raw pinocchio loop, per θ over 10 000", batch_loop * 1e6),
    ]
    print(table(("hands + Jacobian (HOAP-2, 2 hands, 9 joints)", "median µs"), rows))
    print(f"\nbatched / pinocchio loop speed-up: {batch_loop / batch_ours:.1f}×   (python benchmarks/kinematics.py)")


if __name__ == "__main__":
    main()

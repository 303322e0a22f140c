"""The test suite's shared learning (tests/learned.py) tells apart everything ``learn`` reads: a
skill is shared only between calls on the same demonstrations with the same arguments."""

import numpy as np

from pbdqp.scenes import load

from learned import demonstrations_key


def test_the_key_is_the_demonstrations_content_and_the_arguments():
    demos = load("chess").demos
    key = demonstrations_key(demos, (), {})
    assert key == demonstrations_key(load("chess").demos, (), {})  # the same content read again: shared
    poses = np.tile(np.eye(4), (demos.n, 1, 1))
    poses[:, :3, 3] = demos.objects[:, :3]
    others = [demonstrations_key(demos, (), {"variance": 0.9}), demonstrations_key(demos, (0.9,), {}),
              demonstrations_key(demos, (), {"align": False}), demonstrations_key(demos.replace(objects=demos.objects + 1e-12), (), {}),
              demonstrations_key(demos.replace(theta=demos.theta[:, :, ::-1].copy()), (), {}),
              demonstrations_key(demos.replace(frames={"object": poses}), (), {}),
              demonstrations_key(demos.replace(meta={**demos.meta, "robot": {"name": "another"}}), (), {})]
    assert len({key, *others}) == 1 + len(others)

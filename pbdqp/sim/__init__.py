"""Physics simulation of a reproduction (MuJoCo): :class:`~pbdqp.sim.mujoco_scene.MujocoScene`."""

import pytest

from pbdqp.scenes import load


@pytest.fixture(scope="session")
def panda():
    return load("panda_cube").robot


@pytest.fixture(scope="session")
def reaching_set(tmp_path_factory, panda):
    """Ten real-like reaching recordings of the Panda (ROS 1 bags at 500 Hz with jitter, still
    periods of 0.5–2 s, extra joints and topics), one ending far from the others, one cut short."""
    from pbdqp.recordings.synthetic import write_reaching_set

    folder = tmp_path_factory.mktemp("reaching") / "recordings"
    return write_reaching_set(folder, panda, n=10, seed=3)

"""Small URDFs written for the tests: the joint kinds a user's robot may have (negative and
unaligned axes, rpy placements, prismatic joints, joints left out of θ, a tree with two hands)."""

from pathlib import Path

_LIMIT = '<limit lower="-2.5" upper="2.5" effort="1" velocity="1"/>'
_PLIMIT = '<limit lower="-0.2" upper="0.3" effort="1" velocity="1"/>'


def _joint(name, parent, child, xyz, rpy="0 0 0", axis="0 0 1", kind="revolute"):
    limit = _PLIMIT if kind == "prismatic" else _LIMIT
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}</joint><link name="{child}"/>')


def _fixed(name, parent, child, xyz, rpy="0 0 0"):
    return (f'<joint name="{name}" type="fixed"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/></joint><link name="{child}"/>')


def _robot(name, body):
    return f'<?xml version="1.0"?><robot name="{name}"><link name="base"/>{body}</robot>'


#: name → (URDF text, joints (None: every movable joint), hands)
ROBOTS = {
    # iCub-like: axes that are negative, and negative with a round-off component of the other sign
    "negative_axes": (_robot("negative", "".join([
        _joint("j1", "base", "l1", "0 0 0.1", axis="0 0 -1"),
        _joint("j2", "l1", "l2", "0.05 0 0", axis="0 -1 6e-17"),
        _joint("j3", "l2", "l3", "0.2 0 0", axis="-1 2e-17 0"),
        _joint("j4", "l3", "l4", "0.15 0 0", axis="0 -1 -3e-17"),
        _fixed("tip_joint", "l4", "tip", "0.12 0 0")])), None, ("tip",)),
    "unaligned_rpy": (_robot("unaligned", "".join([
        _joint("a", "base", "l1", "0.1 0.02 0.3", rpy="0.3 -0.2 0.5", axis="0.6 0.8 0"),
        _joint("b", "l1", "l2", "0 0.2 0", rpy="0 0.4 0", axis="0 0.6 -0.8"),
        _joint("c", "l2", "l3", "0.15 0 0", rpy="1.0 0 0", axis="-0.48 0.6 0.64"),
        _fixed("tip_joint", "l3", "tip", "0.1 0.05 -0.02", rpy="0.2 0.1 0")])), None, ("tip",)),
    "prismatic": (_robot("prismatic", "".join([
        _joint("lift", "base", "l1", "0 0 0.2", axis="0 0 1", kind="prismatic"),
        _joint("yaw", "l1", "l2", "0 0 0", axis="0 0 1"),
        _joint("reach", "l2", "l3", "0.1 0 0", rpy="0 0.3 0", axis="-1 0 0", kind="prismatic"),
        _joint("pitch", "l3", "l4", "0.05 0 0", axis="0 1 0"),
        _fixed("tip_joint", "l4", "tip", "0.1 0 0")])), None, ("tip",)),
    "locked_joint": (_robot("locked", "".join([
        _joint("a", "base", "l1", "0 0 0.1", axis="0 0 1"),
        _joint("locked", "l1", "l2", "0.1 0 0", rpy="0.1 0 0", axis="1 0 0"),
        _joint("b", "l2", "l3", "0.05 0 0", axis="0 -1 0"),
        _joint("c", "l3", "l4", "0.15 0 0", axis="0 0.8 0.6"),
        _fixed("tip_joint", "l4", "tip", "0.1 0 0")])), ["c", "a", "b"], ("tip",)),
    "two_hands": (_robot("twohands", "".join([
        _joint("torso", "base", "chest", "0 0 0", axis="0 1 0"),
        _joint("r1", "chest", "r_upper", "0 -0.1 0.1", axis="0 -1 1e-17"),
        _joint("r2", "r_upper", "r_lower", "0.1 0 0", rpy="0 0 -0.2", axis="0 0 -1"),
        _fixed("r_tip", "r_lower", "r_hand", "0.12 0 0"),
        _joint("l1", "chest", "l_upper", "0 0.1 0.1", axis="0 1 0"),
        _joint("l2", "l_upper", "l_lower", "0.1 0 0", rpy="0 0 0.2", axis="0.6 0 0.8"),
        _fixed("l_tip", "l_lower", "l_hand", "0.12 0 0")])), None, ("r_hand", "l_hand")),
}


def write(name: str, folder: Path):
    """Write test robot ``name`` into ``folder``; returns (path, joints, hands)."""
    text, joints, hands = ROBOTS[name]
    path = Path(folder) / f"{name}.urdf"
    path.write_text(text)
    return path, joints, hands

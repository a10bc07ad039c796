"""Left-right mirroring of skeletal motion (mimic.ops.mirror) on rig variants."""
from pathlib import Path

import numpy as np
import pytest

from mimic.errors import MimicError
from mimic.formats.bvh import read_bvh
from mimic.ops.mirror import lateral_axis, mirror_channels, mirror_pairs
from mimic.ops.skeleton import Skeleton, forward_kinematics, up_matrix

CMU = Path(__file__).resolve().parents[2] / "src" / "mimic" / "data" / "cmu"
ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def test_pairs_by_name():
    names = ["Hips", "LHipJoint", "RHipJoint", "LeftArm", "RightArm", "LowerBack", "thigh.L", "thigh.R",
             "mixamorig:LeftHand", "mixamorig:RightHand", "foot_l", "foot_r", "l_knee", "r_knee", "Lonely",
             "handLeft", "handRight"]
    p = mirror_pairs(names)
    partner = {names[i]: names[k] for i, k in enumerate(p)}
    assert partner["LHipJoint"] == "RHipJoint" and partner["RightArm"] == "LeftArm"
    assert partner["thigh.L"] == "thigh.R" and partner["mixamorig:RightHand"] == "mixamorig:LeftHand"
    assert partner["foot_l"] == "foot_r" and partner["r_knee"] == "l_knee" and partner["handLeft"] == "handRight"
    assert partner["Hips"] == "Hips" and partner["LowerBack"] == "LowerBack" and partner["Lonely"] == "Lonely"
    assert np.all(p[p] == np.arange(len(names)))                     # an involution


def symmetric_rig(seed: int, up: str = "y", wrapper: bool = False):
    """A left-right symmetric skeleton (lateral axis X in Y-up terms) with random channel layouts:
    every Euler order, partial rotation channels, 6-channel limbs, optionally a static wrapper root."""
    rng = np.random.default_rng(seed)
    C = up_matrix(up).T                         # Y-up -> file axes
    names, parents, offsets, chans = [], [], [], []

    def add(name, parent, off, ch):
        names.append(name)
        parents.append(parent)
        offsets.append(C @ np.asarray(off, dtype=float))
        chans.append(ch)
        return len(names) - 1

    top = -1
    if wrapper:
        top = add("Wrapper", -1, [0, 0, 0], [])
    root = add("Hips", top, [0, 0, 0], ["Xposition", "Yposition", "Zposition"] + [f"{a}rotation" for a in ORDERS[seed % 6]])
    spine = add("Spine", root, [0, 3, 0.2], [f"{a}rotation" for a in ORDERS[(seed + 1) % 6]])
    for side, sx in (("Left", 1), ("Right", -1)):
        k = int(rng.integers(0, 6))       # the same random choice for both sides: draw it once per side pair
        order = ORDERS[(seed + 2) % 6]
        leg = add(f"{side}Leg", root, [sx * 1.5, -1, 0.3], [f"{a}rotation" for a in order])
        add(f"{side}Foot", leg, [sx * 0.2, -6, 0.5], [f"{a}rotation" for a in order[:2]])
        arm = add(f"{side}Arm", spine, [sx * 2, 1, 0], ["Xposition", "Yposition", "Zposition"] +
                  [f"{a}rotation" for a in ORDERS[(seed + 3) % 6]])
        add(f"{side}Hand", arm, [sx * 3, 0, 0.1], ["Zrotation"] if k < 3 else ["Xrotation", "Yrotation"])
    # both sides must share their layouts: the hands' choice came from different draws, so unify
    li, ri = names.index("LeftHand"), names.index("RightHand")
    chans[ri] = list(chans[li])
    skel = Skeleton(names=names, parents=parents, offsets=np.array(offsets), channels=chans,
                    end_parents=[names.index("LeftFoot"), names.index("RightFoot")],
                    end_offsets=[C @ np.array([0.3, -1, 1.0]), C @ np.array([-0.3, -1, 1.0])])
    ch = np.cumsum(rng.normal(size=(20, skel.n_channels)), axis=0) * 12
    return skel, ch


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("up", ["y", "z"])
@pytest.mark.parametrize("wrapper", [False, True])
def test_mirror_of_a_symmetric_rig_reflects_every_joint(seed, up, wrapper):
    skel, ch = symmetric_rig(seed, up, wrapper)
    pairs = mirror_pairs(skel.names)
    axis = lateral_axis(skel, pairs, up)
    assert axis == 0                                           # X is lateral in both authorings
    W = np.eye(3)
    W[axis, axis] = -1
    m = mirror_channels(skel, ch, up)
    P, Pm = forward_kinematics(skel, ch), forward_kinematics(skel, m)
    assert np.abs(Pm - P[:, pairs] @ W.T).max() < 1e-9
    assert np.abs(forward_kinematics(skel, mirror_channels(skel, m, up)) - P).max() < 1e-9


def test_mirror_of_the_cmu_walk():
    skel, ch, _ = read_bvh(CMU / "142_02.bvh")
    ch = ch[:60]
    pairs = mirror_pairs(skel.names)
    assert (pairs != np.arange(skel.n_joints)).sum() == 24
    m = mirror_channels(skel, ch)
    P, Pm = forward_kinematics(skel, ch), forward_kinematics(skel, m)
    W = np.diag([-1.0, 1, 1])
    # the CMU skeleton is only nearly symmetric (e.g. arm offsets 3.45 vs 3.05): close, not exact
    assert np.abs(Pm - P[:, pairs] @ W.T).max() < 1.0
    assert np.allclose(Pm[:, 0], P[:, 0] @ W.T)                  # the root exactly
    assert np.abs(forward_kinematics(skel, mirror_channels(skel, m)) - P).max() < 1e-9


def test_no_pairs_is_an_error():
    skel = Skeleton(names=["a", "b"], parents=[-1, 0], offsets=[[0, 0, 0], [0, 1, 0]],
                    channels=[["Xposition", "Yposition", "Zposition", "Zrotation"], ["Xrotation"]],
                    end_parents=[], end_offsets=np.zeros((0, 3)))
    with pytest.raises(MimicError, match="no left/right joint pairs"):
        mirror_channels(skel, np.zeros((2, 5)))

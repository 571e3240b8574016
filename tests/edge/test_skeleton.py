from types import SimpleNamespace as NS

import numpy as np

from edge import frames, skeleton


def test_layout_is_a_tree_rooted_at_the_palm():
    assert len(skeleton.JOINTS) == 20 and skeleton.PARENTS[0] == -1
    assert len(skeleton.EDGES) == 19
    for p, c in skeleton.EDGES:
        assert p < c  # every chain runs palm -> tip in file order
    assert skeleton.TIPS == (3, 7, 11, 15, 19)
    assert [skeleton.JOINTS[j] for j in skeleton.FINGERS["thumb"]] == ["thumbA", "thumbB", "thumbEnd"]


def test_hop_distance_and_partitions():
    d = skeleton.hop_distance()
    assert d[0, 7] == 4 and d[3, 7] == 7 and d[5, 5] == 0
    parts = skeleton.hop_partitions(max_hop=2, normalize=False)
    assert parts.shape == (3, 20, 20)
    np.testing.assert_array_equal(parts[0], np.eye(20))
    assert parts[1].sum() == 2 * 19 and np.array_equal(parts[1], parts[1].T)
    assert parts[2][0, 5] == 1 and parts[2][0, 4] == 0
    # normalised: the columns of the stacked reachable graph sum to one
    np.testing.assert_allclose(skeleton.hop_partitions(max_hop=2).sum(axis=(0, 1)), np.ones(20), rtol=1e-6)


def test_bone_lengths_on_a_straight_chain():
    pos = np.zeros((20, 3))
    for j in range(1, 20):
        pos[j] = pos[skeleton.PARENTS[j]] + [0, 0.01 * j, 0]
    np.testing.assert_allclose(skeleton.bone_lengths(pos), [0.01 * c for _, c in skeleton.EDGES])


def _vec(x, y, z, w=None):
    return NS(x=x, y=y, z=z) if w is None else NS(x=x, y=y, z=z, w=w)


def test_leap_mapping_reads_the_documented_bones_in_metres():
    # An SDK-shaped hand whose every joint position encodes (digit, bone, end) in millimetres.
    def bone(d, b):  # a rotation about z by an angle that encodes (digit, bone) too
        a = 0.1 * d + 0.01 * b
        return NS(prev_joint=_vec(d, b, 0), next_joint=_vec(d, b, 1), rotation=_vec(0, 0, np.sin(a), np.cos(a)))

    hand = NS(
        arm=NS(next_joint=_vec(100, 200, 300)),
        palm=NS(orientation=_vec(0, 0, 0, 1), position=_vec(9, 9, 9)),
        digits=[NS(bones=[bone(d, b) for b in range(4)]) for d in range(5)],
    )
    identity = frames.SensorFrame(np.eye(3), np.eye(3), np.zeros(3), False)  # the mapping alone, no frame change
    out = frames.leap_hand_to_joints(hand, identity)
    assert out.shape == (20, 7) and out.dtype == np.float32
    np.testing.assert_allclose(out[0, :3], [0.1, 0.2, 0.3])  # wrist, mm -> m
    np.testing.assert_allclose(out[1, :3], [0, 0.002, 0])  # thumbA: thumb intermediate.prev
    np.testing.assert_allclose(out[3, :3], [0, 0.003, 0.001])  # thumbEnd: thumb distal.next
    np.testing.assert_allclose(out[4, :3], [0.001, 0.001, 0])  # indexA: index proximal.prev
    np.testing.assert_allclose(out[19, :3], [0.004, 0.003, 0.001])  # pinkyEnd: pinky distal.next
    np.testing.assert_allclose(out[18, 3:], out[19, 3:])  # an End joint repeats the bone before it, as in SHREC'21
    np.testing.assert_allclose(out[4, 3:], [0, 0, np.sin(0.11), np.cos(0.11)], atol=1e-6)  # indexA: proximal's
    np.testing.assert_allclose(out[2, 3:], [0, 0, np.sin(0.03), np.cos(0.03)], atol=1e-6)  # thumbB: thumb distal's
    np.testing.assert_allclose(out[0, 3:], [0, 0, 0, 1], atol=1e-7)  # palm: the palm's orientation

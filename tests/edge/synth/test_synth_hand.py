"""The kinematic hand: the SHREC'21 layout's rules hold for any pose, and the inverse undoes the forward."""

import numpy as np

from edge.skeleton import FINGERS, bone_lengths
from edge.synth import hand, stats
from edge.synth import rotations as rot


def _pose(n=40, seed=0):
    rng = np.random.default_rng(seed)
    lo, hi = hand.LIMITS[:, 0], hand.LIMITS[:, 1]
    angles = lo + (hi - lo) * rng.uniform(0.2, 0.8, (n, hand.NUM_ANGLES))
    pos = np.array([0.27, 2.42, 0.37]) + rng.normal(0, 0.05, (n, 3))
    return angles, pos, rot.rotvec_to_matrix(rng.normal(0, 1.0, (n, 3)))


def _mean_hand():
    return hand.person(np.random.default_rng(0), stats.load().hand, hand.HandConfig(size_spread=0))


def test_forward_keeps_bones_and_repeats_end_quaternions():
    shape = _mean_hand()
    frames = hand.forward(shape, *_pose())
    assert frames.shape == (40, 20, 7) and frames.dtype == np.float32
    np.testing.assert_allclose(bone_lengths(frames[..., :3].astype(np.float64)), np.broadcast_to(shape.bones, (40, 19)),
                               atol=2e-6)  # float32 positions near 2.4 m
    np.testing.assert_allclose(np.linalg.norm(frames[..., 3:], axis=-1), 1.0, atol=1e-6)
    for chain in FINGERS.values():  # each *End joint repeats the quaternion of the joint before it
        np.testing.assert_array_equal(frames[:, chain[-1], 3:], frames[:, chain[-2], 3:])
    roots = np.linalg.norm(frames[:, [c[0] for c in FINGERS.values()], :3] - frames[:, :1, :3], axis=-1)
    assert ((roots > 0.065) & (roots < 0.095)).all()  # the palm joint sits at the wrist, 7-9 cm from the roots


def test_bones_run_along_their_local_x():
    frames = hand.forward(_mean_hand(), *_pose()).astype(np.float64)
    for chain in FINGERS.values():
        for j, child in zip(chain, chain[1:]):
            d = frames[:, child, :3] - frames[:, j, :3]
            x = rot.quat_to_matrix(frames[:, j, 3:])[..., :, 0]
            np.testing.assert_allclose(np.sum(d * x, -1), np.linalg.norm(d, axis=-1), rtol=1e-4)


def test_inverse_undoes_forward():
    angles, pos, rots = _pose()
    got, got_pos, got_rot = hand.inverse(hand.forward(_mean_hand(), angles, pos, rots))
    np.testing.assert_allclose(got, angles, atol=2e-4)  # float32 quaternions: about 0.01 deg
    np.testing.assert_allclose(got_pos, pos, atol=1e-6)
    np.testing.assert_allclose(got_rot, rots, atol=1e-6)


def test_angles_are_clipped_to_anatomical_limits():
    angles, pos, rots = _pose(n=2)
    angles[0, hand.ANGLE_INDEX["index_pip"]] = np.radians(170)  # past any finger's reach
    got = hand.inverse(hand.forward(_mean_hand(), angles, pos, rots))[0]
    assert np.isclose(got[0, hand.ANGLE_INDEX["index_pip"]], hand.LIMITS[hand.ANGLE_INDEX["index_pip"], 1], atol=1e-3)


def test_measured_limits_fit_inside_the_anatomical_ones():
    measured = np.radians(np.array(stats.load().hand.limits_deg))
    assert (measured[:, 0] >= hand.LIMITS[:, 0] - 1e-9).all() and (measured[:, 1] <= hand.LIMITS[:, 1] + 1e-9).all()


def test_rotation_conversions_round_trip():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 3] < 0] *= -1
    m = rot.quat_to_matrix(q)
    np.testing.assert_allclose(rot.matrix_to_quat(m), q, atol=1e-12)
    np.testing.assert_allclose(rot.rotvec_to_matrix(rot.matrix_to_rotvec(m)), m, atol=1e-12)
    a, f, t = rng.uniform(-1.2, 1.2, (3, 200))
    np.testing.assert_allclose(np.array(rot.swing_twist(rot.compose(a, f, t))), [a, f, t], atol=1e-12)


def test_real_frames_obey_the_model(training_set):
    from edge import shrec

    frames = shrec.read_sequence(training_set / "sequences" / "1.txt")[::10]
    rebuilt = hand.forward(hand.measure_shape(frames), *hand.inverse(frames))
    err = np.linalg.norm(rebuilt[..., :3] - frames[..., :3], axis=-1)
    assert np.median(err) < 0.004  # m; the Leap's palm arches a little, this model's is rigid

"""The Trajectory type, its files, and the verifier, against closed forms."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arm.errors import FileFormatError, InvalidInput
from arm.limits import JointLimits
from arm.trajectory import Trajectory, concatenate, verify_trajectory


def poly(t):
    """An independent reference: q = (t^5 - 2 t^3 + t, 0.3 t^2 - t^4) and its derivatives."""
    t = np.asarray(t, dtype=float)
    q = np.stack([t**5 - 2 * t**3 + t, 0.3 * t**2 - t**4], axis=-1)
    qd = np.stack([5 * t**4 - 6 * t**2 + 1, 0.6 * t - 4 * t**3], axis=-1)
    qdd = np.stack([20 * t**3 - 12 * t, 0.6 - 12 * t**2], axis=-1)
    qddd = np.stack([60 * t**2 - 12, -24 * t], axis=-1)
    return q, qd, qdd, qddd


def quintic_rest(distance, duration):
    """Rest-to-rest minimum-jerk quintic from 0 to ``distance`` (textbook closed form)."""

    def f(t):
        s = np.asarray(t) / duration
        q = distance * (10 * s**3 - 15 * s**4 + 6 * s**5)
        qd = distance / duration * (30 * s**2 - 60 * s**3 + 30 * s**4)
        qdd = distance / duration**2 * (60 * s - 180 * s**2 + 120 * s**3)
        return q, qd, qdd

    return f


def ur5e_like(dof=6, jerk=None):
    lower = -2 * np.pi * np.ones(dof)
    upper = 2 * np.pi * np.ones(dof)
    if dof >= 3:
        lower[2], upper[2] = -np.pi, np.pi
    return JointLimits(
        lower, upper, 3.14159 * np.ones(dof), 8.0 * np.ones(dof), None if jerk is None else jerk
    )


def test_quintic_hermite_reproduces_a_quintic_everywhere():
    knots = np.array([0.0, 0.3, 0.7, 1.2])
    q, qd, qdd, _ = poly(knots)
    traj = Trajectory.from_samples(knots, q, qd, qdd)
    t = np.linspace(0, 1.2, 241)
    ref = poly(t)
    s = traj.sample(t)
    for got, want in zip((s.q, s.qd, s.qdd, s.qddd), ref, strict=True):
        np.testing.assert_allclose(got, want, atol=1e-9)


def test_sample_scalar_shape_and_clamping():
    knots = np.array([0.0, 0.5, 1.0])
    q, qd, qdd, _ = poly(knots)
    traj = Trajectory.from_samples(knots, q, qd, qdd)
    s = traj.sample(0.25)
    assert s.q.shape == (2,) and s.qddd.shape == (2,)
    before, after = traj.sample([-3.0, 7.0]).q
    np.testing.assert_allclose(before, q[0])
    np.testing.assert_allclose(after, q[-1])
    assert traj.duration == 1.0 and traj.dof == 2


def test_resample_ends_exactly_at_duration():
    traj = Trajectory.hold([0.1, 0.2], 0.1234)
    t, q, qd, qdd = traj.resample(125.0)
    assert t[0] == 0.0 and t[-1] == 0.1234
    np.testing.assert_allclose(np.diff(t)[:-1], 1 / 125.0)
    assert q.shape == (t.shape[0], 2) and qd.shape == q.shape and qdd.shape == q.shape
    t2, *_ = Trajectory.hold([0.0], 1.0).resample(500.0)
    assert t2.shape == (501,) and t2[-1] == 1.0


@pytest.mark.parametrize("suffix", [".json", ".csv"])
def test_file_round_trip_is_exact(tmp_path, suffix):
    knots = np.array([0.0, 0.2, 0.9, 1.5])
    q, qd, qdd, _ = poly(knots)
    traj = Trajectory.from_samples(knots, q, qd, qdd)
    path = traj.save(tmp_path / f"traj{suffix}")
    back = Trajectory.load(path)
    t = np.linspace(0, 1.5, 77)
    np.testing.assert_allclose(back.sample(t).q, poly(t)[0], atol=1e-9)
    np.testing.assert_allclose(back.sample(t).qdd, poly(t)[2], atol=1e-9)


def test_to_dict_layout_times_from_zero():
    knots = np.array([0.0, 0.5, 1.0])
    q, qd, qdd, _ = poly(knots)
    data = Trajectory.from_samples(knots, q, qd, qdd).shifted(2.0).to_dict(rate_hz=10)
    assert set(data) == {"t", "q", "qd", "qdd"}
    assert data["t"][0] == 0.0 and data["t"][-1] == pytest.approx(1.0)
    assert len(data["q"]) == 11 and len(data["q"][0]) == 2
    json.dumps(data)


def test_time_scaling_matches_chain_rule():
    knots = np.array([0.0, 0.5, 1.0])
    q, qd, qdd, _ = poly(knots)
    traj = Trajectory.from_samples(knots, q, qd, qdd)
    slow = traj.time_scaled(2.0)
    assert slow.duration == 2.0
    t = np.linspace(0, 1, 11)
    ref = poly(t)
    s = slow.sample(2 * t)
    np.testing.assert_allclose(s.q, ref[0], atol=1e-12)
    np.testing.assert_allclose(s.qd, ref[1] / 2, atol=1e-12)
    np.testing.assert_allclose(s.qdd, ref[2] / 4, atol=1e-12)
    np.testing.assert_allclose(s.qddd, ref[3] / 8, atol=1e-12)


def test_shift_and_concatenate():
    f = quintic_rest(1.0, 2.0)
    knots = np.array([0.0, 2.0])
    a = Trajectory.from_samples(knots, *[np.asarray(v)[:, None] for v in f(knots)])
    hold = Trajectory.hold([1.0], 0.5)
    whole = concatenate([a, hold.shifted(10.0)])
    assert whole.duration == pytest.approx(2.5)
    np.testing.assert_allclose(whole.sample(2.25).q, [1.0])
    np.testing.assert_allclose(whole.sample(1.0).qd, [f(1.0)[1]])
    shifted = a.shifted(3.0)
    assert shifted.t_start == 3.0
    np.testing.assert_allclose(shifted.sample(4.0).q, a.sample(1.0).q)
    with pytest.raises(InvalidInput, match=r"trajectories\[1\]: got 'position jump 1 rad'"):
        concatenate([a, Trajectory.hold([0.0], 1.0)])


def test_bad_input_one_line_errors():
    with pytest.raises(InvalidInput, match=r"t\[2\]: got 0.5, expected a time > 1.0 s"):
        Trajectory.from_samples([0, 1, 0.5], np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2)))
    with pytest.raises(InvalidInput, match=r"qd: got 'shape \(3, 3\)', expected shape \(3, 2\)"):
        Trajectory.from_samples([0, 1, 2], np.zeros((3, 2)), np.zeros((3, 3)))
    q = np.zeros((3, 2))
    q[1, 0] = np.nan
    with pytest.raises(InvalidInput, match=r"q\[1\].*finite"):
        Trajectory.from_samples([0, 1, 2], q, np.zeros((3, 2)))
    with pytest.raises(InvalidInput, match="duration"):
        Trajectory.hold([0.0], 0.0)
    with pytest.raises(InvalidInput, match=r"trajectory.qd: got 'missing'"):
        Trajectory.from_dict({"t": [0, 1], "q": [[0], [1]]})


def test_load_rejects_bad_files(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"t": [0, 0], "q": [[0], [1]], "qd": [[0], [0]], "qdd": [[0], [0]]}')
    with pytest.raises(FileFormatError, match=r"bad.json:t\[1\]"):
        Trajectory.load(bad)
    with pytest.raises(InvalidInput, match=r"path: got '.*x.txt', expected a .json or .csv"):
        Trajectory.load(tmp_path / "x.txt")


def test_verifier_ratios_match_quintic_closed_form():
    distance, duration = 2.0, 1.5
    f = quintic_rest(distance, duration)
    knots = np.array([0.0, duration])
    traj = Trajectory.from_samples(knots, *[np.asarray(v)[:, None] for v in f(knots)])
    peak_v = 1.875 * distance / duration
    peak_a = 5.773502691896258 * distance / duration**2
    limits = JointLimits([-5.0], [5.0], [peak_v / 1.08], [peak_a * 2])
    report = verify_trajectory(traj, limits, rate_hz=1000)
    assert not report.ok
    assert report.max_velocity_ratio == pytest.approx(1.08, rel=1e-6)
    assert report.max_acceleration_ratio == pytest.approx(0.5, rel=1e-4)
    assert report.max_jerk_ratio is None
    assert report.reasons == ["joint 1 velocity 1.08 x limit at t=0.75 s"]
    ok = verify_trajectory(traj, JointLimits([-5.0], [5.0], [peak_v], [peak_a]))
    assert ok.ok and ok.max_velocity_ratio == pytest.approx(1.0, abs=1e-12)


def test_verifier_position_collision_and_jumps():
    traj = Trajectory.hold([0.5, 0.0], 1.0)
    limits = JointLimits([-1.0, -1.0], [0.4, 1.0], [1.0, 1.0], [1.0, 1.0], jerk=[1.0, 1.0])
    report = verify_trajectory(traj, limits, collision_check=lambda q: q[:, 0] > 0.45)
    assert report.position_violation == pytest.approx(0.1)
    assert report.n_collisions == report.sample_rate_hz + 1
    assert report.max_jerk_ratio == 0.0
    assert len(report.reasons) == 2 and "above upper limit by 0.1 rad" in report.reasons[0]
    step = Trajectory([0.0, 1.0, 2.0], [[[0.0, 0.0]], [[0.2, 0.0]]])
    jumped = verify_trajectory(step, JointLimits([-1, -1], [1, 1], [1, 1], [1, 1]))
    assert jumped.max_jump_q == pytest.approx(0.2)
    assert jumped.reasons == ["joint 1 position jumps 0.2 rad between samples"]


def test_verifier_finds_a_peak_between_samples():
    distance, duration = 2.0, 1.5
    f = quintic_rest(distance, duration)
    knots = np.array([0.0, duration])
    traj = Trajectory.from_samples(knots, *[np.asarray(v)[:, None] for v in f(knots)])
    limit = 1.875 * distance / duration  # the peak, reached at t = 0.75 s only
    coarse = verify_trajectory(
        traj, JointLimits([-5.0], [5.0], [limit / 1.00001], [100.0]), rate_hz=7.0
    )
    assert coarse.max_velocity_ratio == pytest.approx(1.00001, abs=1e-12)
    assert not coarse.ok


@settings(max_examples=40, deadline=None)
@given(st.integers(min_value=0, max_value=2**32 - 1))
def test_verifier_never_under_reports_a_peak(seed):
    """Against dense evaluation of each piece with numpy's own polynomial class."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.8, n - 1))])
    traj = Trajectory.from_samples(
        t, rng.uniform(-1, 1, (n, 3)), rng.uniform(-2, 2, (n, 3)), rng.uniform(-5, 5, (n, 3))
    )
    limits = JointLimits(-10 * np.ones(3), 10 * np.ones(3), np.ones(3), np.ones(3), np.ones(3))
    report = verify_trajectory(traj, limits, rate_hz=50.0)
    dense = np.zeros((3, 3))
    for k, h in enumerate(np.diff(t)):
        tau = np.linspace(0.0, h, 4001)
        for j in range(3):
            p = np.polynomial.Polynomial(traj.coeffs[k, :, j])
            for order in (1, 2, 3):
                dense[order - 1, j] = max(dense[order - 1, j], np.abs(p.deriv(order)(tau)).max())
    assert np.all(report.velocity_ratio >= dense[0] * (1 - 1e-9))
    assert np.all(report.acceleration_ratio >= dense[1] * (1 - 1e-9))
    assert np.all(report.jerk_ratio >= dense[2] * (1 - 1e-9))
    # ... and is tight: no more than the dense maximum plus the dense grid's resolution.
    assert np.all(report.velocity_ratio <= dense[0] * (1 + 1e-4) + 1e-9)


def test_an_empty_or_truncated_trajectory_file_says_where(tmp_path):
    # before: both said only "got 'line 1', expected valid JSON"
    path = tmp_path / "move.json"
    path.write_text("")
    with pytest.raises(FileFormatError) as caught:
        Trajectory.load(path)
    assert str(caught.value) == f"{path}: got 'an empty file', expected a trajectory JSON"
    path.write_text('{"t": [0, 1')
    with pytest.raises(FileFormatError) as caught:
        Trajectory.load(path)
    assert str(caught.value) == (
        f"{path}: got \"line 1 column 12: Expecting ',' delimiter\", expected valid JSON"
    )

"""Dense simulation: periodicity at a fixed point, geometry, falls as codes."""

import numpy as np

import jaxwalk as jw


def test_walk_from_a_stable_gait_repeats(hsu_chen_gait):
    model = jw.KneedWalker()
    # (6 steps, 30 samples: the GB/T film's shape, so one compiled program.)
    sim = jw.simulate(model, hsu_chen_gait, steps=6, samples=30)
    assert bool(np.all(np.asarray(sim.alive)))
    # A fixed point repeats: every step equals the gait's step.
    assert np.allclose(sim.steps.step_time, hsu_chen_gait.step_time, atol=1e-9)
    assert np.allclose(sim.speed, hsu_chen_gait.speed, atol=1e-8)
    assert np.allclose(sim.final_state, hsu_chen_gait.state, atol=1e-9)
    # Shapes: steps x phases x samples (x 3 coordinates).
    assert sim.q.shape == (6, 2, 30, 3) and sim.points["hip"].shape == (6, 2, 30, 2)
    # The dense trajectory ends where the record says the phase ended.
    assert np.allclose(sim.t[0, -1, -1], hsu_chen_gait.step_time, atol=1e-12)


def test_world_geometry(hsu_chen_gait):
    model = jw.KneedWalker()
    sim = jw.simulate(model, hsu_chen_gait, steps=6, samples=30)
    gamma = float(model.slope)
    pts = {k: np.asarray(v) for k, v in sim.points.items()}
    # The stance foot's arc centre rolls on the slope line (point feet: it is the
    # contact point), and successive steps advance by the step length along it.
    centre = pts["stance_center"]
    # World (X, Y) to height above the slope line: X sin γ + Y cos γ.
    height = centre[..., 0] * np.sin(gamma) + centre[..., 1] * np.cos(gamma)
    assert np.max(np.abs(height)) < 1e-12
    # The hip moves forward and down the slope over the walk.
    hip = pts["hip"]
    assert hip[-1, -1, -1, 0] > hip[0, 0, 0, 0] and hip[-1, -1, -1, 1] < hip[0, 0, 0, 1]
    # The leg lengths are preserved in the world frame (stance leg rigid).
    leg = np.linalg.norm(hip - centre, axis=-1)
    assert np.allclose(leg, float(model.thigh_length + model.shank_length), atol=1e-12)
    # At each heel strike the swing foot is on the ground.
    assert np.max(np.abs(np.asarray(sim.steps.heel_clearance))) < 1e-9


def test_a_fall_is_a_result_not_an_exception():
    model = jw.SimplestWalker(0.009)
    # (3 steps, the default samples: the shape `jaxwalk simulate --steps 3` runs.)
    sim = jw.simulate(model, [0.6, -0.1, 0.5], steps=3)
    assert sim.result != jw.RESULTS.successful
    alive = np.asarray(sim.alive)
    assert not alive[0] and np.all(np.isnan(np.asarray(sim.speed)[~alive]))
    table = sim.table()
    assert table["result"][0] != "ok"


def test_simulations_of_other_sizes_share_one_program(hsu_chen_gait):
    """Steps and samples are arguments of the simulation's program: 6 steps at 30
    samples and 3 steps at 40 (one 128 x 64 buffer) run one compiled program, and
    the shorter is the longer's first steps, to the bit, its samples at its own
    times."""
    from jaxwalk import _cache

    model = jw.KneedWalker()
    six = jw.simulate(model, hsu_chen_gait, steps=6, samples=30)
    before = dict(_cache.COUNTS)
    three = jw.simulate(model, hsu_chen_gait, steps=3, samples=40)
    two = jw.simulate(model, hsu_chen_gait, steps=1, samples=2)
    assert _cache.COUNTS == before  # neither compiled nor loaded: already in memory
    assert three.q.shape == (3, 2, 40, 3) and three.steps.step_time.shape == (3,)
    np.testing.assert_array_equal(three.steps.step_time, six.steps.step_time[:3])
    np.testing.assert_array_equal(three.steps.section, six.steps.section[:3])
    # Both sample each phase from its start to its end, evenly.
    np.testing.assert_array_equal(three.t[:, :, [0, -1]], six.t[:3, :, [0, -1]])
    assert np.allclose(
        np.diff(np.asarray(three.t), axis=-1).std(axis=-1), 0, atol=1e-15
    )
    # The two-sample simulation is each phase's ends.
    np.testing.assert_array_equal(two.q, six.q[:1, :, [0, -1]])
    assert bool(two.alive[0]) and two.result == jw.RESULTS.successful

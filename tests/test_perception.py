import numpy as np
import pytest

from exorun.perception.pitch import calibrate_baseline_deg, mean_pitch_deg, pitch_deg
from exorun.sim.world import GRAVITY_MPS2, Body, SimWorld
from exorun.types import ImuWindow


def test_pitch_formula_known_vectors():
    g = GRAVITY_MPS2
    acc = np.array([[-g, 0, 0], [-g * np.cos(np.radians(10)), 0, g * np.sin(np.radians(10))], [-1, 0, -1]])
    np.testing.assert_allclose(pitch_deg(acc), [0.0, 10.0, -45.0], atol=1e-9)


def test_calibration_recovers_resting_tilt_from_walking():
    world = SimWorld(Body(resting_tilt_deg=4.0, task_lean_deg={"ramp_ascent": 6.0}), seed=7)
    world.enter("level_ground_walking", "indoor")
    baseline = calibrate_baseline_deg(world.pelvis_imu(10.0, 100.0, "cal"))
    assert baseline == pytest.approx(4.0, abs=0.3)
    world.enter("ramp_ascent", "indoor")
    rel = mean_pitch_deg(world.pelvis_imu(2.0, 100.0, "e")) - baseline
    assert rel == pytest.approx(6.0, abs=0.6)


def test_calibration_refuses_short_windows():
    with pytest.raises(ValueError, match="at least"):
        calibrate_baseline_deg(ImuWindow(np.tile([-9.8, 0, 0], (100, 1)), rate_hz=100.0))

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


def test_camera_settings_build_each_frame_source(tmp_path):
    from PIL import Image

    from exorun.errors import ConfigError
    from exorun.perception.camera import (
        DirectorySettings,
        DirectorySource,
        ImageFileSettings,
        NoCamera,
        NoCameraSettings,
    )
    from exorun.settings import Wiring
    from exorun.sim.camera_settings import SimCameraSettings

    world = SimWorld(Body(resting_tilt_deg=0.0, task_lean_deg={}), seed=3)
    world.enter("stair_ascent", "outdoor")
    sim = SimCameraSettings(size=32)
    assert sim.NEEDS_WORLD and sim.kind == "sim"
    assert sim.build(Wiring(world=world)).capture("x").rgb.shape == (32, 32, 3)
    with pytest.raises(ValueError, match="simulated world"):
        sim.build(Wiring())
    with pytest.raises(ConfigError, match=r"`camera\.size` = 8 is out of range"):
        SimCameraSettings(size=8)

    Image.new("RGB", (8, 6), (1, 2, 3)).save(tmp_path / "f.png")
    assert ImageFileSettings(path=str(tmp_path / "f.png")).build(Wiring()).capture("x").rgb.shape == (6, 8, 3)
    with pytest.raises(ConfigError, match=r"`camera\.path` = .* is not an image file"):
        ImageFileSettings(path=str(tmp_path / "missing.png"))
    assert isinstance(DirectorySettings(path=str(tmp_path), by_task=False).build(Wiring()), DirectorySource)
    with pytest.raises(ConfigError, match=r"`camera\.path` = .* is not a directory"):
        DirectorySettings(path=str(tmp_path / "f.png"), by_task=True)
    with pytest.raises(ConfigError, match=r"`camera\.kind` = 'sim'.*builds 'none'"):
        NoCameraSettings(kind="sim")
    assert isinstance(NoCameraSettings().build(Wiring()), NoCamera)

import pytest

from exorun.app.config import validate
from exorun.errors import ConfigError


@pytest.mark.parametrize("user", ["p1", "p2", "p3"])
def test_every_user_composes_and_validates(make_cfg, user):
    cfg = make_cfg(f"user={user}")
    validate(cfg)
    assert cfg.user.id == user


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("bandit.scale_arms=0", "bandit.scale_arms"),
        ("bandit.delay_arms=abc", "bandit.delay_arms"),
        ("bandit.scale_range_pct=[0,40]", "bandit.scale_range_pct"),
        ("bandit.delay_range_s=[0,0.5]", "bandit.delay_range_s"),
        ("framework.max_iterations=-1", "framework.max_iterations"),
        ("bandit.ridge=0", "bandit.ridge"),
        ("bandit.mask=sometimes", "bandit.mask"),
        ("bandit.context=[task,mood]", "bandit.context"),
        ("session.initial_scale_pct=45", "session.initial_scale_pct"),
        ("track.laps=0", "track.laps"),
        ("+track.tasks.0.name=moonwalk", "track.tasks.0.name"),
        ("user.speech.p_both=1.5", "user.speech.p_both"),
    ],
)
def test_bad_values_name_the_key(make_cfg, override, key):
    if override.startswith("+track"):
        cfg = make_cfg()
        cfg.track.tasks[0].name = "moonwalk"
    else:
        cfg = make_cfg(override)
    with pytest.raises(ConfigError) as err:
        validate(cfg)
    assert f"`{key}`" in str(err.value)


def test_missing_preference_for_a_track_task(make_cfg):
    cfg = make_cfg("~user.preferences.ramp_ascent")
    with pytest.raises(ConfigError, match="ramp_ascent"):
        validate(cfg)


@pytest.mark.parametrize(
    "override",
    [
        "user.preferences=null",
        "user.preferences=5",
        "user.body.task_lean_deg=5",
        "debug=null",
        "ui=null",
        "framework.name=null",
        "track=null",
        "model=",
        "tracking=None",
    ],
)
def test_a_section_replaced_by_a_scalar_or_null_is_one_paragraph(cli, tmp_path, override):
    proc = cli("tracking=none", override, check=False)
    assert proc.returncode == 2 and "ConfigError" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout and not (tmp_path / "outputs").exists()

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


# -- components: each group's `_target_` names settings that check the group's own keys ------------

COMPONENT_OPTIONS = [
    ("framework", "f1"),
    ("framework", "f2"),
    ("framework", "f2_loop"),
    ("framework", "f3"),
    ("framework", "f3_single"),
    ("model", "rules"),
    ("model", "noisy_rules"),
    ("model", "ollama"),
    ("model", "openai_compat"),
    ("camera", "sim"),
    ("camera", "none"),
    ("asr", "text"),
    ("asr", "whisper"),
]


@pytest.mark.parametrize(("group", "option"), COMPONENT_OPTIONS)
def test_every_component_option_names_settings_that_hydra_can_instantiate(make_cfg, group, option):
    from hydra.utils import instantiate

    from exorun.app.config import settings
    from exorun.settings import Option

    cfg = make_cfg(f"{group}={option}")
    validate(cfg)
    made = settings(cfg, group)
    assert isinstance(made, Option) and group == made.SECTION and made.kind == cfg[group].kind
    assert type(instantiate(cfg[group])) is type(made)  # plain Hydra builds the same settings


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("model.steep_deg=0", "model.steep_deg"),
        ("model.gentle_deg=9", "model.gentle_deg"),
        ("camera.size=8", "camera.size"),
        ("asr.max_reprompts=21", "asr.max_reprompts"),
        ("asr.keep_audio=maybe", "asr.keep_audio"),
        ("framework.learn_from=everyone", "framework.learn_from"),
        ("framework.loop=1", "framework.loop"),
        ("bandit.credit=none", "bandit.credit"),
        ("participant.espeak.speed_wpm=10", "participant.espeak.speed_wpm"),
        ("participant.espeak.snr_db=-40", "participant.espeak.snr_db"),
        ("participant.voice=festival", "participant.voice"),
    ],
)
def test_a_components_own_keys_are_checked_by_name(make_cfg, override, key):
    with pytest.raises(ConfigError) as err:
        validate(make_cfg(override))
    assert f"`{key}`" in str(err.value)


@pytest.mark.parametrize(
    ("overrides", "key"),
    [
        (("model=noisy_rules", "model.flip_rate=2"), "model.flip_rate"),
        (("model=ollama", "model.timeout_s=0"), "model.timeout_s"),
        (("model=ollama", "model.retries=11"), "model.retries"),
        (("model=ollama", "model.fallback=guess"), "model.fallback"),
        (("model=ollama", "model.temperature=-1"), "model.temperature"),
        (("model=ollama", "model.base_url=localhost:11434"), "model.base_url"),
        (("model=ollama", "model.base_url=http://10.1.2.3:11434"), "model.base_url"),
        (("model=openai_compat", "model.api_key_env='MY KEY'"), "model.api_key_env"),
        (("asr=whisper", "asr.beam_size=0"), "asr.beam_size"),
        (("asr=whisper", "asr.device=tpu"), "asr.device"),
        (("asr=whisper", "asr.compute_type=int4"), "asr.compute_type"),
        (("asr=whisper", "asr.source.mode=voice"), "asr.source.mode"),
        (("asr=whisper", "asr.source.kind=wav"), "asr.source.path"),
        (("camera=file",), "camera.path"),
        (("camera=directory", "camera.path=/nonexistent/frames"), "camera.path"),
    ],
)
def test_each_options_keys_are_checked_by_name(make_cfg, overrides, key):
    with pytest.raises(ConfigError) as err:
        validate(make_cfg(*overrides))
    assert f"`{key}`" in str(err.value)


def test_a_component_refuses_nan_by_name_even_when_built_directly():
    from exorun.interpret.vlm import OllamaSettings

    fields = dict(
        slope_deg=2.5, gentle_deg=2.5, moderate_deg=5.0, steep_deg=8.0, name="m", base_url="http://127.0.0.1:1",
        allow_remote=False, timeout_s=float("nan"), retries=0, backoff_s=0.0, backoff_max_s=0.0, deadline_s=1.0,
        temperature=0.0, model_seed=0, num_predict=1, keep_alive="1m", image_max_side=64, jpeg_quality=50,
        warm_up=False, fallback="rules",
    )  # fmt: skip
    with pytest.raises(ConfigError, match=r"`model\.timeout_s` = nan is not a finite number"):
        OllamaSettings(**fields)
    assert OllamaSettings(**{**fields, "timeout_s": 3}).timeout_s == 3.0  # an int is a number too


@pytest.mark.parametrize(
    ("overrides", "words"),
    [
        (("model.kind=nope",), ["`model.kind` = 'nope' is not allowed", "rules", "noisy_rules", "ollama"]),
        (("camera.kind=aria",), ["`camera.kind` = 'aria' is not allowed", "directory", "none", "sim"]),
        (("model.kind=ollama",), ["`model.kind` = 'ollama'", "RulesSettings", "instead of overriding its kind"]),
        (("+model.temprature=1",), ["`model.temprature` is not a setting", "steep_deg"]),
        (("model._target_=exorun.nowhere.Settings",), ["`model._target_`", "cannot be imported"]),
        (("model._target_=exorun.sim.world.SimWorld",), ["`model._target_`", "is not a settings class"]),
        (("model._target_=exorun.perception.camera.NoCameraSettings",), ["`model._target_`", "SECTION"]),
        (("~model.steep_deg",), ["missing config key `model.steep_deg`"]),
    ],
)
def test_unknown_kinds_keys_and_targets_are_one_clear_error(make_cfg, overrides, words):
    with pytest.raises(ConfigError) as err:
        validate(make_cfg(*overrides))
    assert all(w in str(err.value) for w in words), str(err.value)
    assert "\n" not in str(err.value)


def test_a_config_from_before_target_existed_still_validates_and_builds(make_cfg, tmp_path):
    """A run directory written before the groups named their `_target_` resumes: each section
    gets the settings its `kind` has in exorun's own config files."""
    from omegaconf import OmegaConf, open_dict

    from exorun.app.factory import build_interpreter, build_policy

    for overrides in ((), ("framework=f1", "model=noisy_rules", "camera=none", "asr=whisper")):
        cfg = make_cfg(*overrides)
        with open_dict(cfg):
            for section in ("framework", "bandit", "model", "camera", "asr", "participant.espeak"):
                del OmegaConf.select(cfg, section)["_target_"]
        validate(cfg)
        assert build_policy(cfg).name == cfg.framework.name
        assert build_interpreter(cfg).name == cfg.model.kind


# -- user and participant: one choice -------------------------------------------------------------


def test_participant_human_selects_the_human_user(make_cfg):
    cfg = make_cfg("participant=human", "user.id=alice")
    assert (cfg.user.id, cfg.user.kind, cfg.participant.kind) == ("alice", "human", "human")
    spelled_out = make_cfg("participant=human", "user=human", "user.id=alice")
    assert spelled_out.user == cfg.user


@pytest.mark.parametrize(
    ("overrides", "words"),
    [
        (("participant=human", "user=p2"), ["`participant=human`", "p2", "user.id=P07"]),
        (("user=human", "user.id=P07"), ["`user.kind` = 'human'", "participant=human"]),
        (("participant=human",), ["`user.id` is required", "participant=human user.id=P07"]),
    ],
)
def test_user_and_participant_must_agree(make_cfg, overrides, words):
    with pytest.raises(ConfigError) as err:
        validate(make_cfg(*overrides))
    assert all(w in str(err.value) for w in words), str(err.value)


# -- rules between groups --------------------------------------------------------------------------


def test_a_device_envelope_narrower_than_the_bandit_range_still_runs(make_cfg):
    """As before the settings objects: the device clamps what it applies, and F3 credits the arm
    nearest to what was applied (a refusal here would also block resuming such runs)."""
    validate(make_cfg("hardware.scale_max_pct=20"))
    validate(make_cfg("hardware.delay_max_s=0.2"))


def test_the_vlm_guard_clamps_to_the_device_envelope(make_cfg):
    from exorun.app.factory import build_interpreter

    vlm = build_interpreter(make_cfg("model=ollama", "framework=f2", "hardware.scale_max_pct=20"))
    assert vlm.ranges == ((0.0, 20.0), (0.0, 0.3))


def test_the_world_is_built_only_for_what_simulates(make_cfg):
    from exorun.app.factory import needs_world

    assert needs_world(make_cfg())  # a simulated participant walks it
    human = ("participant=human", "user.id=P07")
    assert needs_world(make_cfg(*human))  # camera=sim, hardware=sim
    assert needs_world(make_cfg(*human, "camera=none"))  # hardware=sim reads its IMU off it
    assert needs_world(make_cfg(*human, "hardware=mock", "camera=none"))
    assert not needs_world(make_cfg(*human, "hardware=exo", "camera=none"))


def test_the_real_exoskeleton_runs_only_in_real_time(make_cfg):
    """Accelerated time on real motors would tick as fast as the CPU allows: refused at the config."""
    from exorun.app.config import validate

    validate(make_cfg("hardware=exo"))  # the shipped exo config passes
    with pytest.raises(ConfigError, match=r"hardware\.realtime.*real time"):
        validate(make_cfg("hardware=exo", "hardware.realtime=false"))

"""Build a session's components from a validated config. Each config group's `kind` picks
a builder here, so a mock and the real part swap by config group, never by deep `if`s."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from exorun.bandit.arms import ArmGrid
from exorun.bandit.context import ContextEncoder
from exorun.frameworks.base import Policy
from exorun.frameworks.f3 import F3Policy
from exorun.frameworks.recommender import ValueProposalPolicy
from exorun.interpret.base import Interpreter
from exorun.interpret.noisy import NoisyRulesInterpreter
from exorun.interpret.rules import PitchThresholds, RulesInterpreter
from exorun.perception.asr import TextSpeech
from exorun.perception.camera import DirectorySource, FrameSource, ImageFileSource, NoCamera
from exorun.sim.camera import SimCamera
from exorun.records.store import ParticipantStore
from exorun.session.session import Components, SessionSpec, TaskSpec
from exorun.sim.device import SimExo
from exorun.sim.participant import Perception, PhraseBank, SimulatedParticipant, SpeechStyle
from exorun.sim.world import Body, SimWorld
from exorun.tracking.mlflow_tracker import SQLITE_PREFIX, MlflowTracker, NullTracker
from exorun.tracking.sync import BackgroundTracker
from exorun.types import Params


def session_spec(cfg: DictConfig) -> SessionSpec:
    s = cfg.session
    return SessionSpec(
        participant_id=str(cfg.user.id),
        framework=str(cfg.framework.name),
        seed=int(cfg.seed),
        tasks=tuple(TaskSpec(t.name, t.environment) for t in cfg.track.tasks),
        laps=int(cfg.track.laps),
        initial=Params(float(s.initial_scale_pct), float(s.initial_delay_s)),
        imu_capture_s=float(s.imu_capture_s),
        calibration_s=float(s.calibration_s),
        task_walk_s=float(s.task_walk_s),
        trial_walk_s=float(s.trial_walk_s),
        recalibrate=bool(s.recalibrate),
        sigkill_after_records=cfg.debug.sigkill_after_records,
        learn_from_all_frameworks=str(cfg.framework.learn_from) == "all",
    )


def build_policy(cfg: DictConfig) -> Policy:
    f = cfg.framework
    if f.kind == "values":
        return ValueProposalPolicy(str(f.name), bool(f.exemplars), bool(f.loop), int(f.max_iterations))
    b = cfg.bandit
    return F3Policy(
        scale_grid=ArmGrid(*map(float, b.scale_range_pct), int(b.scale_arms)),
        delay_grid=ArmGrid(*map(float, b.delay_range_s), int(b.delay_arms)),
        encoder=ContextEncoder(tuple(b.context)),
        alpha=float(b.alpha),
        ridge=float(b.ridge),
        mask_mode=str(b.mask),
        credit=str(b.credit),
        seed=int(cfg.seed),
        loop=bool(cfg.framework.loop),
        max_iterations=int(cfg.framework.max_iterations),
        name=str(cfg.framework.name),
    )


def build_world(cfg: DictConfig) -> SimWorld:
    if "body" not in cfg.user:  # a real participant: a neutral body for simulated hardware/camera
        return SimWorld(body=Body(resting_tilt_deg=0.0, task_lean_deg={}), seed=int(cfg.seed))
    body = cfg.user.body
    return SimWorld(
        body=Body(
            resting_tilt_deg=float(body.resting_tilt_deg),
            task_lean_deg={k: float(v) for k, v in body.task_lean_deg.items()},
            sway_deg=float(body.get("sway_deg", 1.5)),
            acc_noise_mps2=float(body.get("acc_noise_mps2", 0.25)),
        ),
        seed=int(cfg.seed),
    )


def build_participant(cfg: DictConfig, world: SimWorld) -> Any:
    u, ph = cfg.user, cfg.participant
    if ph.kind == "human":
        from exorun.app.console import HumanParticipant

        return HumanParticipant(
            str(u.id),
            audio_source=build_audio_source(cfg),
            tts=bool(ph.tts),
            questionnaire=bool(ph.questionnaire),
            world=world,
        )
    return SimulatedParticipant(
        participant_id=str(u.id),
        preferences={t: Params(float(p.scale_pct), float(p.delay_s)) for t, p in u.preferences.items()},
        perception=Perception(**OmegaConf.to_container(u.perception)),  # type: ignore[arg-type]
        speech=SpeechStyle(**OmegaConf.to_container(u.speech)),  # type: ignore[arg-type]
        phrases=PhraseBank(
            phrases=OmegaConf.to_container(ph.phrases),  # type: ignore[arg-type]
            ambiguous=list(ph.ambiguous),
            small=list(ph.small),
            large=list(ph.large),
        ),
        world=world,
        patience_iterations=int(u.patience_iterations),
        voice=build_voice(cfg),
    )


def build_voice(cfg: DictConfig) -> Any:
    if cfg.participant.get("voice") != "espeak":
        return None
    from exorun.sim.voice import EspeakVoice

    e = cfg.participant.espeak
    return EspeakVoice(str(e.voice), int(e.speed_wpm), int(e.pitch), e.noise_dbfs, seed=int(cfg.seed))


def build_audio_source(cfg: DictConfig) -> Any:
    """Where a human participant's audio comes from (only with asr=whisper)."""
    if cfg.asr.kind != "whisper":
        return None
    src = cfg.asr.source
    from exorun.perception.audio_sources import MicrophoneSource, WavSource

    if src.kind == "wav":
        return WavSource(str(src.path))
    return MicrophoneSource(int(src.rate_hz), str(src.mode), float(src.seconds))


def build_speech(cfg: DictConfig) -> Any:
    a = cfg.asr
    if a.kind == "text":
        return TextSpeech()
    from exorun.perception.asr import WhisperSpeech

    return WhisperSpeech(
        a.model,
        str(a.device),
        str(a.compute_type),
        a.language,
        int(a.beam_size),
        bool(a.vad_filter),
        float(a.silence_dbfs),
        float(a.no_speech_threshold),
        float(a.min_avg_logprob),
        int(a.cpu_threads),
    )


def build_interpreter(cfg: DictConfig, transport: Any = None) -> Interpreter:
    m = cfg.model
    rules = RulesInterpreter(
        PitchThresholds(float(m.slope_deg), float(m.gentle_deg), float(m.moderate_deg), float(m.steep_deg))
    )
    if m.kind == "rules":
        return rules
    if m.kind == "noisy_rules":
        return NoisyRulesInterpreter(
            rules,
            seed=int(cfg.seed),
            freeze_rate=float(m.freeze_rate),
            ignore_imu_rate=float(m.ignore_imu_rate),
            flip_rate=float(m.flip_rate),
        )
    from exorun.interpret.clients import OllamaChat, OpenAICompatChat, RetryPolicy  # httpx only when needed
    from exorun.interpret.guarded import VlmInterpreter

    retry = RetryPolicy(int(m.retries), float(m.backoff_s), float(m.backoff_max_s), float(m.deadline_s))
    common = {
        "timeout_s": float(m.timeout_s),
        "retry": retry,
        "allow_remote": bool(m.allow_remote),
        "transport": transport,
    }
    client: Any
    if m.kind == "ollama":
        options = {
            "temperature": float(m.temperature),
            "seed": int(m.model_seed),
            "num_predict": int(m.num_predict),
        }
        client = OllamaChat(str(m.base_url), str(m.name), options=options, keep_alive=str(m.keep_alive), **common)
    else:
        key = os.environ.get(str(m.api_key_env), "")
        sampling = {
            "temperature": float(m.temperature),
            "seed": int(m.model_seed),
            "max_tokens": int(m.num_predict),
        }
        headers = {"Authorization": f"Bearer {key}"} if key else None
        client = OpenAICompatChat(str(m.base_url), str(m.name), sampling=sampling, headers=headers, **common)
    return VlmInterpreter(
        client,
        rules,
        fallback=str(m.fallback),
        image_max_side=int(m.image_max_side),
        jpeg_quality=int(m.jpeg_quality),
        scale_range_pct=(0.0, float(cfg.hardware.scale_max_pct)),
        delay_range_s=(0.0, float(cfg.hardware.delay_max_s)),
        warm_up=bool(m.warm_up),
    )


def build_device(cfg: DictConfig, world: SimWorld, run_dir: Path) -> Any:
    h = cfg.hardware
    if h.kind == "sim":
        return SimExo(world, float(h.imu_rate_hz), float(h.scale_max_pct), float(h.delay_max_s))
    from exorun.app.devices import build_exo  # torch and python-can load only when needed

    run_dir.mkdir(parents=True, exist_ok=True)
    return build_exo(cfg, world, run_dir)


def build_camera(cfg: DictConfig, world: SimWorld) -> FrameSource:
    c = cfg.camera
    if c.kind == "sim":
        return SimCamera(world, int(c.size))
    if c.kind == "file":
        return ImageFileSource(str(c.path))
    if c.kind == "directory":
        return DirectorySource(str(c.path), bool(c.by_task))
    return NoCamera()


def build_tracker(cfg: DictConfig, run_dir: Path, launch_dir: Path, parent: Any = None, live: bool = False) -> Any:
    """`live`: the study's parent run, whose children log into it as they go."""
    t = cfg.tracking
    if t.kind == "none":
        return NullTracker()
    tags = {
        "participant": str(cfg.user.id),
        "framework": str(cfg.framework.name),
        "seed": str(cfg.seed),
        "participant_kind": str(cfg.user.kind),
    }
    uri = resolve_uri(str(t.uri), launch_dir)
    if tracking_mode(cfg, live or parent is not None) == "background":
        return BackgroundTracker(uri, str(t.experiment), run_dir, tags, run_dir.name, launch_dir)
    return MlflowTracker(
        uri,
        str(t.experiment),
        cfg,
        run_dir,
        tags,
        run_name=run_dir.name,
        parent=parent if isinstance(parent, MlflowTracker) else None,
        launch_dir=None if live else launch_dir,
    )


def tracking_mode(cfg: DictConfig, in_study: bool) -> str:
    """`auto`: background for one simulated session, where importing mlflow would be most of
    the wall time; foreground (live, in-process) where that import is amortised over many
    sessions (sweep jobs, studies) or negligible and live metrics matter (a real participant)."""
    mode = str(cfg.tracking.get("mode", "auto"))
    if mode != "auto":
        return mode
    if in_study or cfg.participant.kind == "human" or _in_multirun():
        return "foreground"
    return "background"


def _in_multirun() -> bool:
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def resolve_uri(uri: str, launch_dir: Path) -> str:
    """A relative sqlite path is relative to where exorun was launched."""
    prefix = SQLITE_PREFIX
    if uri.startswith(prefix) and not uri.startswith(prefix + "/"):
        path = (launch_dir / uri[len(prefix) :]).resolve()
        path.parent.mkdir(parents=True, exist_ok=True)
        return prefix + str(path)
    return uri


def build_components(cfg: DictConfig, run_dir: Path, launch_dir: Path, parent_tracker: Any = None) -> Components:
    world = build_world(cfg)
    store_root = Path(cfg.store.dir) if cfg.store.dir else run_dir / "participants"
    if not store_root.is_absolute():
        store_root = launch_dir / store_root
    # The participant's lock first: a refused second writer must not have touched the device or its CAN log.
    store = ParticipantStore(store_root, str(cfg.user.id), exclusive=True)
    return Components(
        participant=build_participant(cfg, world),
        device=build_device(cfg, world, run_dir),
        camera=build_camera(cfg, world),
        interpreter=build_interpreter(cfg),
        policy=build_policy(cfg),
        store=store,
        tracker=build_tracker(cfg, run_dir, launch_dir, parent_tracker),
        speech=build_speech(cfg),
        keep_audio=bool(cfg.asr.keep_audio),
        max_reprompts=int(cfg.asr.max_reprompts),
    )

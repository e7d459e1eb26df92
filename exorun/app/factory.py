"""Build a session's components from a validated config.

Each group that builds a component names its settings class with `_target_` (see
`exorun.settings`): `settings(cfg, group).build(wiring)` makes it, so a mock and the real
part swap by config group and nothing here knows their kinds. What stays here is the wiring
between groups: the seed, the device's envelope for the VLM guard, the simulated world
(built only when something simulated reads it), the transport tests inject, and the
participant and tracker, which draw on several groups at once."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from exorun.app.config import clarify_settings, settings, speak_questions, user_day
from exorun.app.sync_cli import SYNC_COMMAND
from exorun.app.threads import apply as apply_threads
from exorun.frameworks.base import Policy
from exorun.interpret.base import Interpreter
from exorun.records.store import ParticipantStore
from exorun.session.session import Components, SessionSpec, TaskSpec
from exorun.settings import Wiring
from exorun.sim.felt import attach_felt
from exorun.sim.intent import SpeechSettings
from exorun.sim.participant import SimulatedParticipant
from exorun.sim.rating import PerceptionSettings
from exorun.sim.speech import Grammar
from exorun.sim.world import Body, SimWorld
from exorun.tracking.mlflow_tracker import SQLITE_PREFIX, MlflowTracker, NullTracker, ParentRun
from exorun.tracking.sync import BackgroundTracker
from exorun.types import Params

SIMULATED_HARDWARE = ("sim", "mock")  # the devices whose IMU reads the simulated world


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
        learn_from_all_frameworks=str(cfg.framework.learn_from) == "all",
    )


def wiring(cfg: DictConfig, world: SimWorld | None = None, transport: Any = None) -> Wiring:
    """What the components get from outside their own group."""
    return Wiring(
        seed=int(cfg.seed),
        envelope=(float(cfg.hardware.scale_max_pct), float(cfg.hardware.delay_max_s)),
        world=world,
        transport=transport,
        bandit=settings(cfg, "bandit"),
    )


def build_policy(cfg: DictConfig) -> Policy:
    return settings(cfg, "framework").build(wiring(cfg))


def build_interpreter(cfg: DictConfig, transport: Any = None) -> Interpreter:
    return settings(cfg, "model").build(wiring(cfg, transport=transport))


def needs_world(cfg: DictConfig) -> bool:
    """A simulated participant walks it, `camera=sim` renders it, `hardware=sim|mock` reads
    its IMU off it; a real participant on the real device with a real camera needs none."""
    return (
        cfg.participant.kind == "simulated"
        or settings(cfg, "camera").NEEDS_WORLD
        or cfg.hardware.kind in SIMULATED_HARDWARE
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


def build_participant(cfg: DictConfig, world: SimWorld | None, run_dir: Path | None = None) -> Any:
    """`user` says who, `participant` how they answer; a simulated one walks `world` and keeps
    its memory in `<run_dir>/oracle.jsonl` (simulation only; none without a run directory)."""
    u, ph = cfg.user, cfg.participant
    if ph.kind == "human":
        from exorun.app.console import HumanParticipant

        return HumanParticipant(
            str(u.id),
            audio_source=settings(cfg, "asr").audio_source(),
            tts=bool(ph.tts),
            questionnaire=bool(ph.questionnaire),
            world=world,
            speak_questions=speak_questions(cfg),
        )
    if world is None:
        raise ValueError("a simulated participant walks the simulated world: pass one")
    day = user_day(cfg)
    return SimulatedParticipant(
        participant_id=str(u.id),
        preferences={t: Params(float(p.scale_pct), float(p.delay_s)) for t, p in u.preferences.items()},
        perception=PerceptionSettings.load(OmegaConf.to_container(u.perception)),  # type: ignore[arg-type]
        speech=SpeechSettings.load(OmegaConf.to_container(u.speech)),  # type: ignore[arg-type]
        grammar=Grammar(split=str(ph.speech_split)),  # type: ignore[arg-type]
        world=world,
        patience_iterations=int(u.patience_iterations),
        # Each session is another day: its own draw of preference drift (exorun.sim.rating). Day 1
        # keys it by the framework alone (as before days existed); a later day adds its number.
        session_key=str(cfg.framework.name) if day == 1 else f"{cfg.framework.name}/day{day}",
        day=day,
        tasks_per_lap=len(cfg.track.tasks),
        voice=build_voice(cfg),
        oracle_path=None if run_dir is None else run_dir / "oracle.jsonl",
    )


def build_voice(cfg: DictConfig) -> Any:
    """The simulated participant's espeak-ng voice (`participant.voice=espeak`), or None: text."""
    if cfg.participant.get("voice") != "espeak":
        return None
    # the participant id is part of the voice's draws: two participants of one seed sound apart
    return settings(cfg, "participant.espeak").build(replace(wiring(cfg), participant=str(cfg.user.id)))


def build_device(cfg: DictConfig, world: SimWorld | None, run_dir: Path) -> Any:
    from exorun.app import devices  # torch and python-can load only for the devices that need them

    return devices.build_device(cfg, world, run_dir)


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
        return BackgroundTracker(uri, str(t.experiment), run_dir, tags, run_dir.name, launch_dir, SYNC_COMMAND)
    return MlflowTracker(
        uri,
        str(t.experiment),
        cfg,
        run_dir,
        tags,
        run_name=run_dir.name,
        parent=parent if isinstance(parent, (MlflowTracker, ParentRun)) else None,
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
    apply_threads(cfg.get("threads"))  # before anything starts a thread pool
    world = build_world(cfg) if needs_world(cfg) else None
    if world is not None and cfg.hardware.kind == "mock":
        # The person feels the torque the simulated motors deliver: a board on the world, made before
        # the device so the loop process gets it with the world (exorun.sim.felt).
        attach_felt(world)
    parts = wiring(cfg, world)
    speech = settings(cfg, "asr")
    store_root = Path(cfg.store.dir) if cfg.store.dir else run_dir / "participants"
    if not store_root.is_absolute():
        store_root = launch_dir / store_root
    # The participant's lock first: a refused second writer must not have touched the device or its CAN log.
    store = ParticipantStore(store_root, str(cfg.user.id), exclusive=True)
    return Components(
        participant=build_participant(cfg, world, run_dir),
        device=build_device(cfg, world, run_dir),
        camera=settings(cfg, "camera").build(parts),
        interpreter=build_interpreter(cfg),
        policy=build_policy(cfg),
        store=store,
        tracker=build_tracker(cfg, run_dir, launch_dir, parent_tracker),
        speech=speech.build(parts),
        keep_audio=speech.keep_audio,
        max_reprompts=speech.max_reprompts,
        clarify=clarify_settings(cfg),
    )

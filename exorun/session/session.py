"""The session state machine: calibration, laps, tasks, user-initiated episodes, iterations.

Each handler does one state's work and returns the next state; `run` checks every
transition against `TRANSITIONS` and emits an `Event` for it. What one iteration does is
`exorun.session.step`; the run directory's files are `exorun.session.runstore`. Records are
written (and fsynced) before the learner updates, so a killed session resumes from its
records; with each episode's captured context (episodes.jsonl) and the simulated device's
state at every step (device.jsonl) a simulated session resumes exactly where it was.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from exorun.device.base import Device
from exorun.errors import DeviceFault
from exorun.frameworks.base import Policy
from exorun.interpret.base import Interpreter, InterpreterInput
from exorun.interpret.clarify import ClarifySettings
from exorun.metrics.episodes import per_lap_metrics
from exorun.perception.camera import FrameSource
from exorun.perception.pitch import calibrate_baseline_deg, mean_pitch_deg
from exorun.records.interaction import Interaction
from exorun.records.store import ParticipantStore
from exorun.session.clock import now
from exorun.session.ports import Participant, RecordListener, Speech, Tracker
from exorun.session.runstore import Numbered, RunStore
from exorun.session.states import TERMINAL, Event, State, check_transition, make_event
from exorun.session.step import IterationStep, Position, Stamp, Unintelligible
from exorun.types import Frame, Params

S = State


@dataclass(frozen=True)
class TaskSpec:
    name: str
    environment: str


@dataclass(frozen=True)
class SessionSpec:
    participant_id: str
    framework: str
    seed: int
    tasks: tuple[TaskSpec, ...]
    laps: int
    initial: Params
    imu_capture_s: float = 2.0
    calibration_s: float = 10.0
    task_walk_s: float = 2.0
    trial_walk_s: float = 3.0
    recalibrate: bool = False
    # A participant's history holds every framework's interactions; by default a policy
    # learns only from its own (so F3 in a study is not trained by F1/F2's trials).
    learn_from_all_frameworks: bool = False


@dataclass
class Components:
    participant: Participant  # SimulatedParticipant or the operator console (HumanParticipant)
    device: Device
    camera: FrameSource  # None from capture() without a camera
    interpreter: Interpreter
    policy: Policy
    store: ParticipantStore
    tracker: Tracker
    speech: Speech | None = None  # None = TextSpeech
    keep_audio: bool = True
    max_reprompts: int = 3
    clarify: ClarifySettings | None = None  # None: never asks back (session.clarify)


@dataclass
class Cursor:
    lap: int = 1
    task_index: int = 0
    task_name: str | None = None
    episode: int = 0
    iteration: int = 0
    params: Params = field(default_factory=lambda: Params(0.0, 0.0))
    baseline_pitch_deg: float = 0.0
    frame: Frame | None = None
    pitch_rel_deg: float = 0.0
    resume_in_episode: bool = False
    recaptured: bool = False  # the episode's context was captured again after a resume
    scene_read: bool = False  # this task's frame and pitch were read at its start (a pre-empting policy)
    preempt: dict[str, Any] | None = None  # what a pre-empting policy set at this task's start


@dataclass(frozen=True)
class SavedContext:
    """A resumed episode's persisted context (episodes.jsonl), its frame already read back."""

    pitch_rel_deg: float
    frame: Frame | None
    recaptured: bool
    preempt: dict[str, Any] | None = None


@dataclass
class SessionResult:
    session_id: str
    state: State
    records: list[Interaction]
    summary: dict[str, Any]
    run_dir: Path


class Session:
    """`listeners` hear every state transition; `record_listeners` hear each record the moment
    it is durable in the run file, before the participant's history has it (fault injection)."""

    def __init__(
        self,
        spec: SessionSpec,
        parts: Components,
        run_dir: str | Path,
        listeners: Sequence[Callable[[Event], None]] = (),
        record_listeners: Sequence[RecordListener] = (),
    ):
        self.spec = spec
        self.parts = parts
        self.listeners = list(listeners)
        self.record_listeners = list(record_listeners)
        self.cursor = Cursor(params=spec.initial)
        self.state = S.SETUP
        self.records: list[Interaction] = []
        self._seq = 0
        self._done_tasks: set[tuple[int, int]] = set()
        self.resumed_finished = False
        self._episode_done_at: tuple[int, int] | None = None
        self._last_info: dict[str, Any] = {}
        # What a resumed simulated session continues from, checked when read (see `_setup`).
        self._saved_device: dict[str, Numbered] = {}  # at → (line number, state)
        self._saved_episodes: list[Numbered] = []
        self._saved_context: SavedContext | None = None
        self.files = RunStore(run_dir)
        self.run_dir = self.files.dir
        self.resumed = self.files.resumed
        self.session_id = self.files.open(spec.participant_id, spec.framework, spec.seed)
        self._stamp = Stamp(self.session_id, spec.participant_id, spec.framework, spec.seed)
        self._step = IterationStep(
            parts.participant,
            parts.interpreter,
            parts.policy,
            parts.device,
            parts.speech,
            trial_walk_s=spec.trial_walk_s,
            max_reprompts=parts.max_reprompts,
            keep_audio=self.files.save_audio if parts.keep_audio else None,
            clarify=parts.clarify,
        )
        self._resume_at = "start"  # the device checkpoint a resumed session continues from
        self._handlers: dict[State, Callable[[], State]] = {
            S.SETUP: self._setup,
            S.CALIBRATE: self._calibrate,
            S.LAP_START: self._lap_start,
            S.TASK_START: self._task_start,
            S.EPISODE_START: self._episode_start,
            S.ITERATION: self._iteration,
            S.TASK_END: self._task_end,
            S.LAP_END: self._lap_end,
        }

    # -- driver ---------------------------------------------------------------------------
    def run(self) -> SessionResult:
        try:
            with self.parts.device:
                while self.state not in TERMINAL:
                    nxt = self._handlers[self.state]()
                    self._transition(nxt)
                self._done()
        except BaseException as exc:  # includes KeyboardInterrupt: record the abort, re-raise
            if self.state is not S.DONE:
                self._transition(S.ABORTED, {"error": f"{type(exc).__name__}: {exc}"})
                self.parts.tracker.finish("KILLED" if isinstance(exc, KeyboardInterrupt) else "FAILED")
            raise
        finally:
            self.files.close()
            self.parts.store.close()
        return SessionResult(self.session_id, self.state, self.records, self.summary, self.run_dir)

    def _transition(self, nxt: State, info: dict[str, Any] | None = None) -> None:
        check_transition(self.state, nxt)
        self._seq += 1
        event = make_event(self._seq, self.state, nxt, self.cursor, info or self._last_info)
        self._last_info = {}
        self.state = nxt
        self.files.append_event(event.to_dict())
        for listener in self.listeners:
            listener(event)

    # -- states -------------------------------------------------------------------------
    def _setup(self) -> State:
        store = self.parts.store
        if self.resumed:
            self.records = self.files.read_records()
            if self._replayable:  # all the run's own files are checked before any is used
                self._saved_device = self.files.read_checkpoints()
                self._saved_episodes = self.files.read_episodes()
            store.reconcile(self.records)  # a kill between the two appends loses nothing
        history = store.history()
        if not self.spec.learn_from_all_frameworks:
            history = [r for r in history if r.framework == self.spec.framework]
        self.parts.policy.rebuild(history)
        self.parts.tracker.start(self.session_id, resumed=self.resumed)
        if self.resumed:
            self.parts.tracker.catch_up(self.records)
            if self._restore_cursor():
                return S.DONE
            self._saved_context = self._load_context()  # its frame is read before the device moves
        calibration = store.calibration()
        # `recalibrate` means at this session's start: a resumed session keeps its own calibration.
        if calibration is None or (self.spec.recalibrate and calibration.get("session_id") != self.session_id):
            return S.CALIBRATE
        self.cursor.baseline_pitch_deg = float(calibration["baseline_pitch_deg"])
        self._last_info = {**self._last_info, "calibration": "reused"}
        if self.resumed:
            self._restore_device()
        else:
            self._checkpoint("start")
        return S.LAP_START

    def _calibrate(self) -> State:
        first_level = next((t for t in self.spec.tasks if t.name == "level_ground_walking"), None)
        self.parts.participant.begin_task("level_ground_walking", first_level.environment if first_level else "indoor")
        window = self.parts.device.read_pelvis_imu(self.spec.calibration_s, "calibration")
        baseline = calibrate_baseline_deg(window)
        self._checkpoint("start")  # before the calibration is saved: a resume that reuses it restores this
        self.parts.store.save_calibration(
            {
                "baseline_pitch_deg": baseline,
                "duration_s": len(window.acc_mps2) / window.rate_hz,
                "samples": len(window.acc_mps2),
                "session_id": self.session_id,
                "timestamp": now(),
            }
        )
        self.cursor.baseline_pitch_deg = baseline
        self._last_info = {"baseline_pitch_deg": round(baseline, 3)}
        return S.LAP_START

    def _lap_start(self) -> State:
        return S.TASK_START

    def _task_start(self) -> State:
        c = self.cursor
        task = self.spec.tasks[c.task_index]
        c.task_name = task.name
        if (c.lap, c.task_index) in self._done_tasks:
            return S.TASK_END
        if (c.lap, c.task_index) == self._episode_done_at:
            # Resumed right after this task's episode ended: the task is over, not re-asked; what
            # was set at its start is carried to its progress line from the episode's context.
            self._episode_done_at = None
            c.preempt = self._saved_preempt(c.lap, c.task_index)
            return S.TASK_END
        self.parts.participant.begin_task(task.name, task.environment)
        # The participant walks the setting carried over (a fresh or resumed device is at zero).
        self.parts.device.apply(c.params)
        if c.resume_in_episode:
            c.resume_in_episode = False
            if not self._reuse_context():
                self._capture_context(recaptured=True)
            return S.ITERATION
        self._preempt()
        self.parts.device.walk(self.spec.task_walk_s, self._label())
        if self.parts.participant.wants_episode(c.params, self._label()):
            return S.EPISODE_START
        return S.TASK_END

    def _preempt(self) -> None:
        """A pre-empting policy (F4) sets the task's assistance before anyone asks: the scene
        (frame + pelvis pitch, read now and kept as the episode's context) tells the task."""
        c, p = self.cursor, self.parts
        c.scene_read, c.preempt = False, None
        preempt = getattr(p.policy, "preempt", None)
        if preempt is None or not getattr(p.policy, "preempts", True):
            return
        self._read_scene()
        c.scene_read = True
        request = InterpreterInput("", c.pitch_rel_deg, c.frame, c.params, key=f"{self._label()}/S")
        scene = p.interpreter.interpret(request).interpretation
        decision = preempt(scene, c.params, self._label())
        if decision is None:
            return
        c.params = p.device.apply(decision.params)
        c.preempt = {"scene_task": scene.locomotion_task, "params": c.params.to_dict(), "detail": decision.detail}

    def _episode_start(self) -> State:
        c = self.cursor
        c.episode += 1
        c.iteration = 0
        if c.scene_read:  # read at the task's start: the episode keeps that context
            c.recaptured = False
            self._persist_context()
        else:
            self._capture_context()
        return S.ITERATION

    def _iteration(self) -> State:
        c, p = self.cursor, self.parts
        c.iteration += 1
        at = Position(
            c.lap, c.task_name or "", c.task_index, c.episode, c.iteration, c.params, c.pitch_rel_deg, c.frame
        )
        outcome = self._step.run(at, self._stamp)
        if isinstance(outcome, Unintelligible):  # no policy step
            c.iteration -= 1
            self._last_info = {"end": "unintelligible", "likert": None, "notice": outcome.notice}
            return S.TASK_END
        self._checkpoint(at.label)  # before the record, so no record lacks the device state after it
        record = self._record(outcome.interaction)
        # Durable first (run file, then participant history), learn second.
        self.files.append_record(record)
        for listener in self.record_listeners:
            listener(record, len(self.records) + 1)
        p.store.append(record)
        self.records.append(record)
        p.tracker.log_iteration(record, step=len(self.records))
        p.participant.observe(record, p.device.state())  # the operator console shows what just happened
        if not outcome.no_change:
            p.policy.learn(record)
        c.params = outcome.applied
        end = outcome.interaction.episode_end
        self._last_info = {"likert": outcome.interaction.likert, "end": end}
        if outcome.notice is not None:
            self._last_info["notice"] = outcome.notice
        return S.ITERATION if end is None else S.TASK_END

    def _record(self, interaction: Interaction) -> Interaction:
        """The record as the run file, the history, the policy and the tracker take it."""
        if self.cursor.recaptured:  # a real participant's resumed episode: its frame and pitch were taken anew
            return interaction.with_context(recaptured=True)
        return interaction

    def _task_end(self) -> State:
        c = self.cursor
        if (c.lap, c.task_index) not in self._done_tasks:
            self._done_tasks.add((c.lap, c.task_index))
            self._checkpoint(f"{self._label()}/end")
            self.files.append_progress(
                {
                    "lap": c.lap,
                    "task_index": c.task_index,
                    "task": c.task_name,
                    "params": c.params.to_dict(),
                    "episode": c.episode,
                    "preempt": c.preempt,
                    "timestamp": now(),
                }
            )
        c.scene_read, c.preempt = False, None
        if c.task_index + 1 < len(self.spec.tasks):
            c.task_index += 1
            return S.TASK_START
        return S.LAP_END

    def _lap_end(self) -> State:
        c = self.cursor
        lap_records = [r for r in self.records if r.lap == c.lap]
        metrics = per_lap_metrics(lap_records, c.lap)[f"lap_{c.lap}"]
        self.parts.tracker.log_lap(c.lap, metrics)
        self._last_info = {"metrics": metrics}
        if c.lap < self.spec.laps:
            c.lap += 1
            c.task_index = 0
            return S.LAP_START
        return S.DONE

    def _done(self) -> None:
        if not self.resumed_finished:
            answers = self.parts.participant.finish(self.session_id)  # e.g. the NASA-TLX questionnaire
            if answers:
                self.files.write_questionnaire(answers)
                self.parts.store.append_questionnaire(answers)
        self.summary = self._summary()
        self.files.write_summary(self.summary)
        self.parts.tracker.finish("FINISHED", summary=self.summary)

    # -- helpers --------------------------------------------------------------------------
    def _label(self) -> str:
        return f"L{self.cursor.lap}/T{self.cursor.task_index}"

    def _capture_context(self, recaptured: bool = False) -> None:
        """Frame + pelvis pitch for the episode; the loop reuses them (thesis §3.6.9). Written to
        episodes.jsonl before the episode's first record, so a resumed episode reuses them."""
        self._read_scene()
        self.cursor.recaptured = recaptured
        self._persist_context()

    def _read_scene(self) -> None:
        c, p = self.cursor, self.parts
        label = f"{self._label()}/E"
        c.frame = p.camera.capture(label, c.task_name)
        window = p.device.read_pelvis_imu(self.spec.imu_capture_s, label)
        c.pitch_rel_deg = mean_pitch_deg(window) - c.baseline_pitch_deg

    def _persist_context(self) -> None:
        c, p = self.cursor, self.parts
        recaptured = c.recaptured
        frame_file = None
        if c.frame is not None and self._replayable:  # a real participant's episode is never replayed
            frame_file = self.files.save_frame(c.lap, c.task_index, c.episode, c.frame)
        self.files.append_episode(
            {
                "lap": c.lap,
                "task_index": c.task_index,
                "task": c.task_name,
                "episode": c.episode,
                "pitch_rel_deg": c.pitch_rel_deg,
                "frame": frame_file,
                "frame_source": None if c.frame is None else c.frame.source,
                "recaptured": recaptured,
                "device_t_s": p.device.state().get("t_s"),
                "preempt": c.preempt,
                "timestamp": now(),
            }
        )

    def _reuse_context(self) -> bool:
        """Continue a resumed episode from its persisted context; False when there is none to
        reuse (a real participant has moved on since; or the run predates episodes.jsonl)."""
        saved, self._saved_context = self._saved_context, None
        if saved is None:
            return False
        c = self.cursor
        c.pitch_rel_deg, c.frame, c.recaptured = saved.pitch_rel_deg, saved.frame, saved.recaptured
        c.preempt = saved.preempt
        return True

    def _saved_preempt(self, lap: int, task_index: int) -> dict[str, Any] | None:
        """What a pre-empting policy set at this task's start, from its last episode's context."""
        for _, saved in reversed(self._saved_episodes):
            if (saved["lap"], saved["task_index"]) == (lap, task_index):
                return saved.get("preempt")
        return None

    def _load_context(self) -> SavedContext | None:
        """The context the episode a resume re-enters was captured with, if it is to be reused."""
        c = self.cursor
        if not (c.resume_in_episode and self._replayable):
            return None
        key = (c.lap, c.task_index, c.episode)
        found = next(
            ((n, e) for n, e in reversed(self._saved_episodes) if (e["lap"], e["task_index"], e["episode"]) == key),
            None,
        )
        if found is None:
            return None
        number, saved = found
        frame = None
        if saved["frame"] is not None:
            frame = self.files.load_frame(number, saved["frame"], saved["frame_source"])
        return SavedContext(float(saved["pitch_rel_deg"]), frame, bool(saved["recaptured"]), saved.get("preempt"))

    @property
    def _replayable(self) -> bool:
        """A simulated participant's session can be continued exactly; a person's cannot."""
        return self.parts.participant.kind != "human"

    def _checkpoint(self, at: str) -> None:
        """Note the device state at a step a resumed session may continue from (None: a real device)."""
        state = self.parts.device.checkpoint()
        if state is not None:
            self.files.append_checkpoint(at, state)

    def _restore_device(self) -> None:
        """A simulated session's device continues from where the killed run had left it (clock,
        ramp, gait), so everything after happens at the same simulated times."""
        if not (self._replayable and self._resume_at in self._saved_device):
            return
        number, saved = self._saved_device[self._resume_at]
        try:
            self.parts.device.restore(saved)
        except (DeviceFault, ValueError) as exc:
            raise self.files.refused_checkpoint(number, exc) from None

    def _restore_cursor(self) -> bool:
        """Position the cursor after the last durable step; True when the run had finished."""
        c = self.cursor
        progress = self.files.read_progress()
        self._done_tasks = {(p["lap"], p["task_index"]) for p in progress}
        calibration = self.parts.store.calibration()
        if calibration is not None:
            c.baseline_pitch_deg = float(calibration["baseline_pitch_deg"])
        last_progress = progress[-1] if progress else None
        last_rec = self.records[-1] if self.records else None
        if last_progress:
            c.params = Params.from_dict(last_progress["params"])
            c.episode = int(last_progress["episode"])
            self._resume_at = f"L{last_progress['lap']}/T{last_progress['task_index']}/end"
            c.lap, c.task_index = self._next_position(last_progress["lap"], last_progress["task_index"])
        if last_rec and (last_rec.lap, last_rec.task_index) not in self._done_tasks:
            c.lap, c.task_index = last_rec.lap, last_rec.task_index
            c.params = last_rec.params_after
            c.episode = last_rec.episode
            c.iteration = last_rec.iteration
            self._resume_at = f"L{c.lap}/T{c.task_index}/I{c.iteration}"
            c.resume_in_episode = last_rec.episode_end is None
            if not c.resume_in_episode:
                self._episode_done_at = (c.lap, c.task_index)
        finished = c.lap > self.spec.laps
        self.resumed_finished = finished and self.files.finished
        self._last_info = {
            "resumed_from": {
                "lap": c.lap,
                "task_index": c.task_index,
                "iteration": c.iteration,
                "records": len(self.records),
            }
        }
        if finished:
            self.summary = self._summary()
        return finished

    def _next_position(self, lap: int, task_index: int) -> tuple[int, int]:
        if task_index + 1 < len(self.spec.tasks):
            return lap, task_index + 1
        return lap + 1, 0

    def _summary(self) -> dict[str, Any]:
        return {
            "session_id": self.session_id,
            "participant": self.spec.participant_id,
            "framework": self.spec.framework,
            "seed": self.spec.seed,
            "interactions": len(self.records),
            "baseline_pitch_deg": self.cursor.baseline_pitch_deg,
            "laps": per_lap_metrics(self.records, self.spec.laps),
            "device": self.parts.device.stats(),
        }

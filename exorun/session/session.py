"""The session state machine: calibration, laps, tasks, user-initiated episodes, iterations.

Each handler does one state's work and returns the next state; `run` checks every
transition against `TRANSITIONS` and emits an `Event` for it. Records are written (and
fsynced) before the learner updates, so a killed session resumes from its records; with
each episode's captured context (episodes.jsonl) and the simulated device's state at every
step (device.jsonl) a simulated session resumes exactly where it was.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import yaml

from exorun.device.base import Device
from exorun.errors import CorruptFileError, DeviceFault
from exorun.frameworks.base import Decision, Policy, likert_reward
from exorun.interpret.base import Interpreter, InterpreterInput
from exorun.metrics.episodes import SATISFIED, per_lap_metrics
from exorun.perception.asr import TextSpeech
from exorun.perception.audio import write_wav
from exorun.perception.camera import FrameSource, load_image
from exorun.perception.pitch import calibrate_baseline_deg, mean_pitch_deg
from exorun.records.interaction import Interaction, record_id
from exorun.records.jsonl import Check, JsonlWriter, corrupt_file_error, iter_numbered, read_json, read_jsonl
from exorun.records.store import ParticipantStore
from exorun.records.validate import (
    check_device_checkpoint,
    check_episode,
    check_progress,
    check_record,
    check_session,
)
from exorun.session.states import TERMINAL, Event, State, check_transition, make_event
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
    # Fault injection for the kill-and-resume test: SIGKILL ourselves after writing this
    # many records to the run file but before the participant history (the worst moment).
    sigkill_after_records: int | None = None
    # A participant's history holds every framework's interactions; by default a policy
    # learns only from its own (so F3 in a study is not trained by F1/F2's trials).
    learn_from_all_frameworks: bool = False


@dataclass
class Components:
    participant: Any  # SimulatedParticipant or the operator console (HumanParticipant)
    device: Device
    camera: FrameSource
    interpreter: Interpreter
    policy: Policy
    store: ParticipantStore
    tracker: Any  # exorun.tracking.mlflow_tracker.Tracker
    speech: Any = None  # exorun.perception.asr.Speech; None = TextSpeech
    keep_audio: bool = True
    max_reprompts: int = 3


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


@dataclass(frozen=True)
class SavedContext:
    """A resumed episode's persisted context (episodes.jsonl), its frame already read back."""

    pitch_rel_deg: float
    frame: Frame | None
    recaptured: bool


@dataclass
class SessionResult:
    session_id: str
    state: State
    records: list[dict[str, Any]]
    summary: dict[str, Any]
    run_dir: Path


class Session:
    def __init__(
        self,
        spec: SessionSpec,
        parts: Components,
        run_dir: str | Path,
        listeners: Sequence[Callable[[Event], None]] = (),
    ):
        self.spec = spec
        self.parts = parts
        self.run_dir = Path(run_dir)
        self.listeners = list(listeners)
        self.cursor = Cursor(params=spec.initial)
        self.state = S.SETUP
        self.records: list[dict[str, Any]] = []
        self._seq = 0
        self._done_tasks: set[tuple[int, int]] = set()
        self.resumed_finished = False
        self._episode_done_at: tuple[int, int] | None = None
        self._last_info: dict[str, Any] = {}
        # What a resumed simulated session continues from, checked when read (see `_setup`).
        self._saved_device: dict[str, tuple[int, dict[str, Any]]] = {}  # at → (line number, state)
        self._saved_episodes: list[tuple[int, dict[str, Any]]] = []  # (line number, entry)
        self._saved_context: SavedContext | None = None
        meta_path = self.run_dir / "session.json"
        self.resumed = (self.run_dir / "interactions.jsonl").exists() or meta_path.exists()
        self.session_id = self._load_or_make_session_id(meta_path)
        self._writer = JsonlWriter(self.run_dir / "interactions.jsonl")
        self._progress = JsonlWriter(self.run_dir / "progress.jsonl")
        self._events = JsonlWriter(self.run_dir / "events.jsonl", fsync=False)
        self._episodes = JsonlWriter(self.run_dir / "episodes.jsonl")
        self._device_log = JsonlWriter(self.run_dir / "device.jsonl")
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
            for w in (self._writer, self._progress, self._events, self._episodes, self._device_log):
                w.close()
            self.parts.store.close()
        return SessionResult(self.session_id, self.state, self.records, self.summary, self.run_dir)

    def _transition(self, nxt: State, info: dict[str, Any] | None = None) -> None:
        check_transition(self.state, nxt)
        self._seq += 1
        event = make_event(self._seq, self.state, nxt, self.cursor, info or self._last_info)
        self._last_info = {}
        self.state = nxt
        self._events.append(event.to_dict())
        for listener in self.listeners:
            listener(event)

    # -- states -------------------------------------------------------------------------
    def _setup(self) -> State:
        store = self.parts.store
        if self.resumed:
            self.records = read_jsonl(self.run_dir / "interactions.jsonl", check=check_record)
            if self._replayable:  # all the run's own files are checked before any is used
                device = _read_numbered(self.run_dir / "device.jsonl", check_device_checkpoint)
                self._saved_device = {line["at"]: (number, line["device"]) for number, line in device}
                self._saved_episodes = _read_numbered(self.run_dir / "episodes.jsonl", check_episode)
            store.reconcile(self.records)  # a kill between the two appends loses nothing
        history = store.history()
        if not self.spec.learn_from_all_frameworks:
            history = [r for r in history if r["framework"] == self.spec.framework]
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
                "timestamp": _now(),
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
            # Resumed right after this task's episode ended: the task is over, not re-asked.
            self._episode_done_at = None
            return S.TASK_END
        self.parts.participant.begin_task(task.name, task.environment)
        # The participant walks the setting carried over (a fresh or resumed device is at zero).
        self.parts.device.apply(c.params)
        if c.resume_in_episode:
            c.resume_in_episode = False
            if not self._reuse_context():
                self._capture_context(recaptured=True)
            return S.ITERATION
        self.parts.device.walk(self.spec.task_walk_s, self._label())
        if self.parts.participant.wants_episode(c.params, self._label()):
            return S.EPISODE_START
        return S.TASK_END

    def _episode_start(self) -> State:
        c = self.cursor
        c.episode += 1
        c.iteration = 0
        self._capture_context()
        return S.ITERATION

    def _iteration(self) -> State:
        c, p = self.cursor, self.parts
        c.iteration += 1
        label = f"{self._label()}/I{c.iteration}"
        t0 = time.perf_counter()
        heard, speech_meta = self._hear(label)
        t_speech = time.perf_counter()
        if not heard.ok:  # nothing intelligible after the re-prompts: no policy step
            c.iteration -= 1
            self._last_info = {
                "end": "unintelligible",
                "likert": None,
                "notice": f"no intelligible feedback after {p.max_reprompts} re-prompts; episode ended",
            }
            return S.TASK_END
        transcript = heard.text
        exemplar = p.policy.exemplar(c.task_name or "")
        out = p.interpreter.interpret(
            InterpreterInput(
                transcript,
                c.pitch_rel_deg,
                c.frame,
                c.params,
                ask_values=p.policy.asks_values,
                exemplar=exemplar,
                key=label,
            )
        )
        if out.no_change:  # the guard's fallback: keep the parameters, tell the operator
            decision = Decision(c.params, {"no_change": True})
        else:
            decision = p.policy.propose(out.interpretation, c.params, label)
        detail = dict(decision.detail)
        if p.policy.asks_values:
            detail["exemplar"] = (
                None if exemplar is None else {"likert": exemplar["likert"], **exemplar["params_after"]}
            )
        t_policy = time.perf_counter()
        applied = p.device.apply(decision.params)
        p.device.walk(self.spec.trial_walk_s, label)  # the participant tries the new setting
        likert = int(p.participant.rate(applied, label))
        reward = likert_reward(likert)
        end = self._episode_end(likert)
        rec = Interaction(
            record_id=record_id(self.session_id, c.lap, c.task_index, c.iteration),
            session_id=self.session_id,
            participant=self.spec.participant_id,
            framework=self.spec.framework,
            seed=self.spec.seed,
            lap=c.lap,
            task=c.task_name or "",
            task_index=c.task_index,
            episode=c.episode,
            iteration=c.iteration,
            transcript=transcript,
            pelvis_pitch_deg=round(c.pitch_rel_deg, 4),
            interpretation=out.interpretation.to_dict(),
            params_before=c.params.to_dict(),
            params_after=applied.to_dict(),
            decision=detail,
            interpreter={**(out.meta or {"name": p.interpreter.name}), "notes": list(out.notes)},
            speech=speech_meta,
            likert=likert,
            reward=reward,
            episode_end=end,
            latency_s={
                "speech": round(t_speech - t0, 6),
                "asr": round(float(speech_meta.get("asr", {}).get("latency_s", 0.0)), 6),
                "interpreter": round(out.latency_s, 6),
                "policy": round(t_policy - t_speech - out.latency_s, 6),
            },
            timestamp=_now(),
        ).to_dict()
        if c.recaptured:  # a real participant's resumed episode: its frame and pitch were taken anew
            rec["context"] = {"recaptured": True}
        self._checkpoint(label)  # before the record, so no record lacks the device state after it
        # Durable first (run file, then participant history), learn second.
        self._writer.append(rec)
        if self.spec.sigkill_after_records == len(self.records) + 1:
            os.kill(os.getpid(), signal.SIGKILL)
        p.store.append(rec)
        self.records.append(rec)
        p.tracker.log_iteration(rec, step=len(self.records))
        observe = getattr(p.participant, "observe", None)
        if observe is not None:  # the operator console shows what just happened
            observe(rec, p.device.state())
        if not out.no_change:
            p.policy.learn(rec)
        c.params = applied
        self._last_info = {"likert": likert, "end": end}
        if out.meta.get("fallback") or out.meta.get("unsafe"):
            self._last_info["notice"] = "; ".join(out.notes)
        return S.ITERATION if end is None else S.TASK_END

    def _task_end(self) -> State:
        c = self.cursor
        if (c.lap, c.task_index) not in self._done_tasks:
            self._done_tasks.add((c.lap, c.task_index))
            self._checkpoint(f"{self._label()}/end")
            self._progress.append(
                {
                    "lap": c.lap,
                    "task_index": c.task_index,
                    "task": c.task_name,
                    "params": c.params.to_dict(),
                    "episode": c.episode,
                    "timestamp": _now(),
                }
            )
        if c.task_index + 1 < len(self.spec.tasks):
            c.task_index += 1
            return S.TASK_START
        return S.LAP_END

    def _lap_end(self) -> State:
        c = self.cursor
        lap_records = [r for r in self.records if r["lap"] == c.lap]
        metrics = per_lap_metrics(lap_records, c.lap)[f"lap_{c.lap}"]
        self.parts.tracker.log_lap(c.lap, metrics)
        self._last_info = {"metrics": metrics}
        if c.lap < self.spec.laps:
            c.lap += 1
            c.task_index = 0
            return S.LAP_START
        return S.DONE

    def _done(self) -> None:
        finish = getattr(self.parts.participant, "finish", None)
        if finish is not None and not self.resumed_finished:
            answers = finish(self.session_id)  # e.g. the NASA-TLX questionnaire
            if answers:
                _write_json(self.run_dir / "questionnaire.json", answers)
                self.parts.store.append_questionnaire(answers)
        self.summary = self._summary()
        _write_json(self.run_dir / "summary.json", self.summary)
        self.parts.tracker.finish("FINISHED", summary=self.summary)

    # -- helpers --------------------------------------------------------------------------
    def _hear(self, label: str) -> tuple[Any, dict[str, Any]]:
        """The participant's feedback as text; silence or mumbling is re-prompted."""
        p = self.parts
        speech = p.speech or TextSpeech()
        meta: dict[str, Any] = {"source": getattr(speech, "name", "text"), "reprompts": 0, "audio": []}
        heard = None
        for attempt in range(p.max_reprompts + 1):
            lab = label if attempt == 0 else f"{label}/R{attempt}"
            utterance = p.participant.utter(self.cursor.params, lab)
            heard = speech.listen(utterance)
            if utterance.audio is not None and p.keep_audio:
                path = write_wav(self.run_dir / "audio" / (lab.replace("/", "_") + ".wav"), utterance.audio)
                meta["audio"].append(str(path.relative_to(self.run_dir)))
            if utterance.intended_text is not None:
                meta["intended_text"] = utterance.intended_text  # simulation only, for analysis
            meta["asr"] = heard.meta
            if heard.ok:
                break
            meta["reprompts"] = attempt + 1
            if attempt < p.max_reprompts:
                reprompt = getattr(p.participant, "reprompt", None)
                if reprompt is not None:
                    reprompt(heard.reason)
        assert heard is not None
        return heard, meta

    def _label(self) -> str:
        return f"L{self.cursor.lap}/T{self.cursor.task_index}"

    def _capture_context(self, recaptured: bool = False) -> None:
        """Frame + pelvis pitch for the episode; the loop reuses them (thesis §3.6.9). Written to
        episodes.jsonl before the episode's first record, so a resumed episode reuses them."""
        c, p = self.cursor, self.parts
        label = f"{self._label()}/E"
        c.frame = p.camera.capture(label, c.task_name)
        window = p.device.read_pelvis_imu(self.spec.imu_capture_s, label)
        c.pitch_rel_deg = mean_pitch_deg(window) - c.baseline_pitch_deg
        c.recaptured = recaptured
        frame_file = None
        if c.frame is not None and self._replayable:  # a real participant's episode is never replayed
            frame_file = f"frames/L{c.lap}_T{c.task_index}_E{c.episode}.png"
            _write_png(self.run_dir / frame_file, c.frame)
        self._episodes.append(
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
                "timestamp": _now(),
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
        return True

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
            frame = Frame(self._load_frame(number, saved["frame"]).rgb, saved["frame_source"])
        return SavedContext(float(saved["pitch_rel_deg"]), frame, bool(saved["recaptured"]))

    def _load_frame(self, line: int, name: str) -> Frame:
        """The PNG an episodes.jsonl line names, opened only if it lies inside the run directory
        (its check allows only `frames/<name>.png`; a symlink could still point anywhere)."""
        episodes = self.run_dir / "episodes.jsonl"
        path = (self.run_dir / name).resolve()
        if not path.is_relative_to(self.run_dir.resolve()):
            problem = f"resolves to {path}, outside the run directory, so exorun did not open it"
        elif not path.is_file():
            problem = "does not exist"
        else:
            try:
                return load_image(path)
            except OSError as exc:  # a damaged PNG is not a disk error
                problem = f"is not a readable image ({exc})"
        raise CorruptFileError(
            f"{episodes} line {line} names the episode's frame {name}, which {problem}. exorun stopped before "
            f"using it; nothing was recorded. Put back the frame the session wrote, or remove line {line} of "
            "episodes.jsonl: the resumed episode then captures its context anew (its remaining records say "
            "`context: {recaptured: true}`)."
        )

    @property
    def _replayable(self) -> bool:
        """A simulated participant's session can be continued exactly; a person's cannot."""
        return getattr(self.parts.participant, "kind", None) != "human"

    def _checkpoint(self, at: str) -> None:
        """Note the device state at a step a resumed session may continue from (None: a real device)."""
        state = self.parts.device.checkpoint()
        if state is not None:
            self._device_log.append({"at": at, "device": state})

    def _restore_device(self) -> None:
        """A simulated session's device continues from where the killed run had left it (clock,
        ramp, gait), so everything after happens at the same simulated times."""
        if not (self._replayable and self._resume_at in self._saved_device):
            return
        number, saved = self._saved_device[self._resume_at]
        try:
            self.parts.device.restore(saved)
        except (DeviceFault, ValueError) as exc:
            # Valid on its own, refused by this run's device (e.g. more ticks than its own rate allows):
            # resuming again would fail again, so name the line the doctor quarantines.
            what = f"is a checkpoint the device refuses ({exc})"
            err = corrupt_file_error(self.run_dir / "device.jsonl", number, what)
            raise CorruptFileError(
                f"{err} Without that line the resume continues with the device at rest, no longer exactly like "
                "an uninterrupted run."
            ) from None

    def _episode_end(self, likert: int) -> str | None:
        c, policy = self.cursor, self.parts.policy
        if likert >= SATISFIED:
            return "satisfied"
        if not policy.loop:
            return "single_shot"
        if c.iteration >= policy.max_iterations:
            return "iteration_cap"
        if c.iteration >= getattr(self.parts.participant, "patience_iterations", 10**9):
            return "gave_up"
        return None

    def _restore_cursor(self) -> bool:
        """Position the cursor after the last durable step; True when the run had finished."""
        c = self.cursor
        progress = read_jsonl(self.run_dir / "progress.jsonl", check=check_progress)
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
        if last_rec and (last_rec["lap"], last_rec["task_index"]) not in self._done_tasks:
            c.lap, c.task_index = last_rec["lap"], last_rec["task_index"]
            c.params = Params.from_dict(last_rec["params_after"])
            c.episode = last_rec["episode"]
            c.iteration = last_rec["iteration"]
            self._resume_at = f"L{c.lap}/T{c.task_index}/I{c.iteration}"
            c.resume_in_episode = last_rec["episode_end"] is None
            if not c.resume_in_episode:
                self._episode_done_at = (c.lap, c.task_index)
        finished = c.lap > self.spec.laps
        self.resumed_finished = finished and (self.run_dir / "summary.json").exists()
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

    def _load_or_make_session_id(self, meta_path: Path) -> str:
        if meta_path.exists():
            meta = read_json(meta_path, check=check_session)
            self._check_same_run(meta_path, meta)
            return meta["session_id"]
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%S")
        sid = f"{self.spec.participant_id}-{self.spec.framework}-{stamp}-{uuid.uuid4().hex[:6]}"
        self.run_dir.mkdir(parents=True, exist_ok=True)
        _write_json(
            meta_path,
            {
                "session_id": sid,
                "participant": self.spec.participant_id,
                "framework": self.spec.framework,
                "seed": self.spec.seed,
                "created": _now(),
                # The CLI writes config.yaml before the session starts; in-process sessions may have none.
                "config_sha256": _sha256(self.run_dir / "config.yaml"),
            },
        )
        return sid

    def _check_same_run(self, meta_path: Path, meta: dict[str, Any]) -> None:
        """A resume continues the run session.json describes, under the config it began with: an
        edited config.yaml would append another participant's (or seed's) records to this run."""
        config = self.run_dir / "config.yaml"
        original = meta.get("config_sha256")
        if original is not None and _sha256(config) != original:
            hydra_copy = self.run_dir / ".hydra" / "config.yaml"
            if _sha256(hydra_copy) == original:
                changed = _changed_keys(hydra_copy, config)
                what = f"changed: {', '.join(changed)}" if changed else "its content differs"
                restore = f"Restore it with `cp {hydra_copy} {config}` (Hydra's copy, identical to the original)"
            else:
                what = "it is missing" if not config.exists() else "its content differs"
                # Hydra keeps its copy unresolved, so where the config has interpolations it is no backup.
                restore = "Restore the original config.yaml (the run's .hydra/config.yaml is not an identical copy)"
            raise CorruptFileError(
                f"{config} no longer matches the run it belongs to ({what}; session.json holds the SHA-256 of the "
                f"config the run began with, {original[:12]}…). exorun stopped before using it, so nothing was "
                f"recorded under the changed config. {restore}, then resume again; to run under a changed config, "
                "start a new run."
            )
        spec = {"participant": self.spec.participant_id, "framework": self.spec.framework, "seed": self.spec.seed}
        differ = [f"{k} {spec[k]!r} where session.json says {meta[k]!r}" for k in spec if spec[k] != meta[k]]
        if not differ:
            return
        if original is not None:  # config.yaml is the one the run began with: session.json was edited
            raise CorruptFileError(
                f"{meta_path} does not match the run's config.yaml, which is unchanged since the run began "
                f"(config.yaml has {'; '.join(differ)}). exorun stopped before using it; nothing was recorded. "
                "Set them back to config.yaml's values, then resume again."
            )
        raise CorruptFileError(
            f"{config} no longer matches the run it belongs to: it has {'; '.join(differ)}. exorun stopped "
            "before using it, so nothing was recorded under the changed config. Restore the original config.yaml, "
            "then resume again; to run under a changed config, start a new run."
        )


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="microseconds")


def _read_numbered(path: Path, check: Check) -> list[tuple[int, dict[str, Any]]]:
    """`read_jsonl` that keeps each entry's line number, for a message about a valid line that
    names something missing."""
    return list(iter_numbered(path, check))


def _sha256(path: Path) -> str | None:
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


def _changed_keys(original: Path, edited: Path, most: int = 5) -> list[str]:
    """The dotted keys whose values differ between two YAML configs (empty when either is unreadable)."""
    try:
        a, b = (_flatten(yaml.safe_load(p.read_text())) for p in (original, edited))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return []
    keys = sorted(k for k in a.keys() | b.keys() if a.get(k, ...) != b.get(k, ...))
    return keys[:most] + ([f"{len(keys) - most} more"] if len(keys) > most else [])


def _flatten(value: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(value, dict):
        return {prefix: value}
    out: dict[str, Any] = {}
    for k, v in value.items():
        out.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
    return out


def _write_png(path: Path, frame: Frame) -> None:
    """Lossless, so a resumed episode shows the interpreter the very same pixels."""
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:  # durable before episodes.jsonl names it
        Image.fromarray(frame.rgb).save(fh, format="PNG")
        fh.flush()
        os.fsync(fh.fileno())


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=float))
    os.replace(tmp, path)

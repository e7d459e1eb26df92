"""A session's run directory: every file the session writes there, and reads back to resume.

    session.json          the session's id, participant, framework, seed and config hash
    interactions.jsonl    one record per iteration (the source of truth)
    progress.jsonl        one line per finished task
    events.jsonl          the state machine's transitions (not fsynced: a view, not a record)
    episodes.jsonl        each episode's context (pitch, frame), before its first record
    device.jsonl          a simulated device's state at each step a resume may continue from
    frames/*.png          the episodes' frames (simulated participants only)
    audio/*.wav           what the participant said, when audio is kept
    summary.json          the finished session's summary
    questionnaire.json    the participant's answers after the session (the operator console)

Every line is durable when its `append_*` returns. Everything read back is checked first
(`exorun.records.validate`): a damaged file is a `CorruptFileError` naming it and its line.
"""

from __future__ import annotations

import hashlib
import json
import os
import uuid
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import yaml

from exorun.errors import CorruptFileError
from exorun.perception.audio import Audio, write_wav
from exorun.perception.camera import load_image
from exorun.records.interaction import Interaction
from exorun.records.jsonl import JsonlWriter, corrupt_file_error, iter_numbered, read_json, read_jsonl
from exorun.records.validate import (
    check_device_checkpoint,
    check_episode,
    check_progress,
    check_session,
    read_interactions,
)
from exorun.session.clock import now
from exorun.types import Frame

Numbered = tuple[int, dict[str, Any]]  # (1-based line number, entry)


class RunStore:
    """The run directory of one session. `open` first (it reads or creates session.json and
    opens the writers); `close` at the end."""

    def __init__(self, run_dir: str | Path):
        self.dir = Path(run_dir)
        self.session_path = self.dir / "session.json"
        self.records_path = self.dir / "interactions.jsonl"
        self.progress_path = self.dir / "progress.jsonl"
        self.events_path = self.dir / "events.jsonl"
        self.episodes_path = self.dir / "episodes.jsonl"
        self.device_path = self.dir / "device.jsonl"
        self.summary_path = self.dir / "summary.json"
        # A run that wrote anything is resumed, not started again.
        self.resumed = self.records_path.exists() or self.session_path.exists()
        self._writers: dict[str, JsonlWriter] = {}

    # -- session.json ---------------------------------------------------------------------
    def open(self, participant: str, framework: str, seed: int) -> str:
        """The session's id: session.json's, checked to be this run's (`check_same_run`), or a
        new one written to a new session.json. Then the run files are opened for appending."""
        if self.session_path.exists():
            meta = read_json(self.session_path, check=check_session)
            self.check_same_run(meta, participant, framework, seed)
            session_id = meta["session_id"]
        else:
            session_id = self._create(participant, framework, seed)
        self._writers = {
            "records": JsonlWriter(self.records_path),
            "progress": JsonlWriter(self.progress_path),
            "events": JsonlWriter(self.events_path, fsync=False),
            "episodes": JsonlWriter(self.episodes_path),
            "device": JsonlWriter(self.device_path),
        }
        return session_id

    def _create(self, participant: str, framework: str, seed: int) -> str:
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%S")
        session_id = f"{participant}-{framework}-{stamp}-{uuid.uuid4().hex[:6]}"
        self.dir.mkdir(parents=True, exist_ok=True)
        write_json(
            self.session_path,
            {
                "session_id": session_id,
                "participant": participant,
                "framework": framework,
                "seed": seed,
                "created": now(),
                # The CLI writes config.yaml before the session starts; in-process sessions may have none.
                "config_sha256": sha256(self.dir / "config.yaml"),
            },
        )
        return session_id

    def check_same_run(self, meta: dict[str, Any], participant: str, framework: str, seed: int) -> None:
        """A resume continues the run session.json describes, under the config it began with: an
        edited config.yaml would append another participant's (or seed's) records to this run."""
        config = self.dir / "config.yaml"
        original = meta.get("config_sha256")
        if original is not None and sha256(config) != original:
            hydra_copy = self.dir / ".hydra" / "config.yaml"
            if sha256(hydra_copy) == original:
                changed = changed_keys(hydra_copy, config)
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
        spec = {"participant": participant, "framework": framework, "seed": seed}
        differ = [f"{k} {spec[k]!r} where session.json says {meta[k]!r}" for k in spec if spec[k] != meta[k]]
        if not differ:
            return
        if original is not None:  # config.yaml is the one the run began with: session.json was edited
            raise CorruptFileError(
                f"{self.session_path} does not match the run's config.yaml, which is unchanged since the run began "
                f"(config.yaml has {'; '.join(differ)}). exorun stopped before using it; nothing was recorded. "
                "Set them back to config.yaml's values, then resume again."
            )
        raise CorruptFileError(
            f"{config} no longer matches the run it belongs to: it has {'; '.join(differ)}. exorun stopped "
            "before using it, so nothing was recorded under the changed config. Restore the original config.yaml, "
            "then resume again; to run under a changed config, start a new run."
        )

    # -- writing --------------------------------------------------------------------------
    def append_record(self, record: Interaction) -> None:
        self._writers["records"].append(record.to_dict())  # dicts only at the file boundary

    def append_progress(self, entry: dict[str, Any]) -> None:
        self._writers["progress"].append(entry)

    def append_event(self, event: dict[str, Any]) -> None:
        self._writers["events"].append(event)

    def append_episode(self, entry: dict[str, Any]) -> None:
        self._writers["episodes"].append(entry)

    def append_checkpoint(self, at: str, device: dict[str, Any]) -> None:
        self._writers["device"].append({"at": at, "device": device})

    def save_frame(self, lap: int, task_index: int, episode: int, frame: Frame) -> str:
        """The episode's frame as a lossless PNG (a resumed episode shows the interpreter the very
        same pixels), durable before episodes.jsonl names it; returns that name."""
        name = f"frames/L{lap}_T{task_index}_E{episode}.png"
        write_png(self.dir / name, frame)
        return name

    def save_audio(self, label: str, audio: Audio) -> str:
        """One recording of the participant; returns its path relative to the run directory."""
        path = write_wav(self.dir / "audio" / (label.replace("/", "_") + ".wav"), audio)
        return str(path.relative_to(self.dir))

    def write_summary(self, summary: dict[str, Any]) -> None:
        write_json(self.summary_path, summary)

    def write_questionnaire(self, answers: dict[str, Any]) -> None:
        write_json(self.dir / "questionnaire.json", answers)

    @property
    def finished(self) -> bool:
        """The run wrote its summary (it ended)."""
        return self.summary_path.exists()

    def close(self) -> None:
        for writer in self._writers.values():
            writer.close()

    # -- reading back (a resume) ----------------------------------------------------------
    def read_records(self) -> list[Interaction]:
        return read_interactions(self.records_path)

    def read_progress(self) -> list[dict[str, Any]]:
        return read_jsonl(self.progress_path, check=check_progress)

    def read_checkpoints(self) -> dict[str, Numbered]:
        """Each device checkpoint by the step it was taken at (`start`, `L1/T0/I2`, `L1/T0/end`)."""
        return {
            line["at"]: (number, line["device"])
            for number, line in iter_numbered(self.device_path, check_device_checkpoint)
        }

    def read_episodes(self) -> list[Numbered]:
        """Every episode context, with its line number (for a message about a frame it names)."""
        return list(iter_numbered(self.episodes_path, check_episode))

    def load_frame(self, line: int, name: str, source: str) -> Frame:
        """The PNG an episodes.jsonl line names, opened only if it lies inside the run directory
        (its check allows only `frames/<name>.png`; a symlink could still point anywhere)."""
        path = (self.dir / name).resolve()
        if not path.is_relative_to(self.dir.resolve()):
            problem = f"resolves to {path}, outside the run directory, so exorun did not open it"
        elif not path.is_file():
            problem = "does not exist"
        else:
            try:
                return Frame(load_image(path).rgb, source)
            except OSError as exc:  # a damaged PNG is not a disk error
                problem = f"is not a readable image ({exc})"
        raise CorruptFileError(
            f"{self.episodes_path} line {line} names the episode's frame {name}, which {problem}. exorun stopped "
            f"before using it; nothing was recorded. Put back the frame the session wrote, or remove line {line} of "
            "episodes.jsonl: the resumed episode then captures its context anew (its remaining records say "
            "`context: {recaptured: true}`)."
        )

    def refused_checkpoint(self, line: int, exc: Exception) -> CorruptFileError:
        """A device.jsonl line valid on its own that this run's device refuses (e.g. more ticks than
        its own rate allows): resuming again would fail again, so name the line the doctor quarantines."""
        what = f"is a checkpoint the device refuses ({exc})"
        err = corrupt_file_error(self.device_path, line, what)
        return CorruptFileError(
            f"{err} Without that line the resume continues with the device at rest, no longer exactly like "
            "an uninterrupted run."
        )


def sha256(path: Path) -> str | None:
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


def changed_keys(original: Path, edited: Path, most: int = 5) -> list[str]:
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


def write_png(path: Path, frame: Frame) -> None:
    """Lossless and fsynced."""
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        Image.fromarray(frame.rgb).save(fh, format="PNG")
        fh.flush()
        os.fsync(fh.fileno())


def write_json(path: Path, data: dict[str, Any]) -> None:
    """A whole JSON file, replaced atomically (a reader sees the old or the new one)."""
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=float))
    os.replace(tmp, path)

"""Console progress for a running session (rich; plain lines when not a terminal)."""

from __future__ import annotations

import logging
import sys
from collections.abc import Sequence
from typing import TextIO

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from exorun.session.states import Event


def progress_bar(console: Console, enabled: bool = True) -> Progress:
    """The one progress bar style: description, bar, done/total, elapsed."""
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=True,
        disable=not enabled,
    )


class ConsoleLogHandler(logging.StreamHandler):
    """A log handler writing to whatever `sys.stderr` is when a record comes, not the stream of
    when logging was set up: inside a progress display that is rich's redirect, which prints the
    line above the bar instead of through it (conf/hydra/job_logging/exorun_console.yaml)."""

    def __init__(self) -> None:
        super().__init__(sys.stderr)

    @property  # type: ignore[override]
    def stream(self) -> TextIO:
        return sys.stderr

    @stream.setter
    def stream(self, value: TextIO) -> None:
        pass  # always the current sys.stderr


class SessionProgress:
    """Advances one step per task walked; logs each finished episode. `tasks`: the track's task
    names in order; a task's start event still carries the cursor's previous task (the session
    names the new one only as it handles the start), so the label reads the name by index."""

    def __init__(self, console: Console, total_tasks: int, enabled: bool = True, tasks: Sequence[str] = ()):
        self.console = console
        self.enabled = enabled
        self.tasks = tuple(tasks)
        self.progress = progress_bar(console, enabled)
        self.task_id = self.progress.add_task("session", total=total_tasks)

    def __enter__(self) -> SessionProgress:
        self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()

    def label(self, event: Event) -> str:
        """`lap 2 · ramp_ascent`: the task starting now."""
        index = event.task_index
        if 0 <= index < len(self.tasks):
            return f"lap {event.lap} · {self.tasks[index]}"
        return f"lap {event.lap}"  # no task list: the event's own name is the previous task's

    def __call__(self, event: Event) -> None:
        if not self.enabled:
            return
        if event.dst == "task_start":
            self.progress.update(self.task_id, description=self.label(event))
        elif event.dst == "task_end":
            self.progress.advance(self.task_id)
        if event.src == "iteration" and event.info.get("notice"):
            self.console.log(f"[yellow]operator notice[/] (lap {event.lap} · {event.task}): {event.info['notice']}")
        if event.src == "iteration" and event.info.get("end"):
            self.console.log(
                f"lap {event.lap} · {event.task}: episode {event.episode} ended "
                f"{event.info['end']} after {event.iteration} iteration(s), Likert {event.info['likert']}"
            )
        elif event.dst == "lap_start" and event.src == "calibrate":
            self.console.log(f"calibrated: baseline pelvis pitch {event.info['baseline_pitch_deg']:+.2f}°")

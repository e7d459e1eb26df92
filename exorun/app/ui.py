"""Console progress for a running session (rich; plain lines when not a terminal)."""

from __future__ import annotations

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


class SessionProgress:
    """Advances one step per task walked; logs each finished episode."""

    def __init__(self, console: Console, total_tasks: int, enabled: bool = True):
        self.console = console
        self.enabled = enabled
        self.progress = progress_bar(console, enabled)
        self.task_id = self.progress.add_task("session", total=total_tasks)

    def __enter__(self) -> SessionProgress:
        self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()

    def __call__(self, event: Event) -> None:
        if not self.enabled:
            return
        if event.dst == "task_start":
            self.progress.update(self.task_id, description=f"lap {event.lap} · {event.task or ''}")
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

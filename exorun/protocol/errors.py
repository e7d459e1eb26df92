"""The one error a protocol file raises: where in the file, what is wrong, what is allowed."""

from __future__ import annotations

from exorun.errors import ConfigError


class ProtocolError(ConfigError):
    """A protocol that cannot run. `path` is the key path inside the file (`study.sessions[1].blocks[0]`);
    the loader adds the file's name, so the operator reads one paragraph naming all three."""

    def __init__(self, path: str, problem: str, allowed: str = "", source: str | None = None) -> None:
        self.path, self.problem, self.allowed, self.source = path, problem, allowed, source
        super().__init__(self._text())

    def _text(self) -> str:
        where = f"{self.source}: " if self.source else ""
        allowed = f" {self.allowed}" if self.allowed else ""
        return f"{where}`{self.path}` {self.problem}.{allowed}".replace("..", ".")

    def in_file(self, source: str) -> ProtocolError:
        """The same error, naming the file it was found in."""
        return ProtocolError(self.path, self.problem, self.allowed, source)

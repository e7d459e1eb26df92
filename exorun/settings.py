"""How a config group becomes a component: settings objects that check their own keys.

Each config group that builds a component (`model`, `framework`, `bandit`, `camera`, `asr`,
`participant.espeak`) names with Hydra's `_target_` a frozen, keyword-only dataclass declared
beside the component it builds (`exorun.interpret.rules.RulesSettings` beside
`RulesInterpreter`). Its fields are the group's keys, each declared with the check it must
pass, so a bad value is refused the moment the settings are made — by
`exorun.app.config.validate`, before anything is built or written — with a message naming the
key. `build(wiring)` then makes the component from the checked values and the little it needs
from outside its group (`Wiring`). This is how MABWiser's learning-policy objects work: small
parameter objects that validate themselves before the bandit they describe is built.

A new component plugs in with a settings class and a config file whose `_target_` names it;
neither the factory nor the validation changes. This module sits on the ground layer
(docs/architecture.md), so every component package and everything above can use it.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Self

from exorun.errors import ConfigError
from exorun.safety import DELAY_MAX_S, SCALE_MAX_PCT

Check = Callable[[str, Any], Any]  # (config key, value) -> the value as the component uses it


# -- value checks: each raises ConfigError naming the key, or returns the value normalised ----------


def check_integer(key: str, value: Any, lo: int, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"`{key}` must be an integer, got {value!r}")
    if value < lo or (hi is not None and value > hi):
        bound = f">= {lo}" if hi is None else f"between {lo} and {hi}"
        raise ConfigError(f"`{key}` = {value} is out of range: it must be {bound}.")
    return value


def check_number(
    key: str, value: Any, lo: float | None = None, hi: float | None = None, open_lo: bool = False
) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"`{key}` must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"`{key}` = {value} is not a finite number: NaN and ±inf are never valid.")
    bad_lo = lo is not None and (value <= lo if open_lo else value < lo)
    bad_hi = hi is not None and value > hi
    if bad_lo or bad_hi:
        lo_txt = "" if lo is None else (f"> {lo}" if open_lo else f">= {lo}")
        hi_txt = "" if hi is None else f"<= {hi}"
        raise ConfigError(
            f"`{key}` = {value} is out of range: it must be {' and '.join(t for t in (lo_txt, hi_txt) if t)}."
        )
    return float(value)


def check_choice(key: str, value: Any, allowed: Iterable[str]) -> str:
    allowed = tuple(allowed)
    if value not in allowed:
        raise ConfigError(f"`{key}` = {value!r} is not allowed; choose one of: {', '.join(allowed)}.")
    return value


def check_bool(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"`{key}` must be true or false, got {value!r}")
    return value


def check_text(key: str, value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise ConfigError(f"`{key}` must be a non-empty string, got {value!r}")
    return value


def finite_entry(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"`{key}` holds {value!r}: every entry must be a finite number.")
    return float(value)


def _is_list(value: Any) -> bool:
    return isinstance(value, Sequence) and not isinstance(value, str | bytes)


def _two(key: str, value: Any, what: str) -> tuple[float, float]:
    if not _is_list(value) or len(value) != 2:
        raise ConfigError(f"`{key}` must be a {what} pair, got {value!r}")
    a, b = (finite_entry(key, v) for v in value)
    return a, b


def check_safe_range(key: str, value: Any, limit: float, unit: str) -> tuple[float, float]:
    """A [low, high] range inside 0..limit, as the bandit's arms span it."""
    lo, hi = _two(key, value, "[low, high]")
    if not (0.0 <= lo < hi <= limit):
        raise ConfigError(
            f"`{key}` = [{lo}, {hi}] is outside the safe range: it must satisfy 0 <= low < high <= {limit} {unit}."
        )
    return lo, hi


def check_pair(key: str, value: Any, lo: float, hi: float, unit: str) -> tuple[float, float]:
    """A [min, max] pair of finite numbers with lo <= min < max <= hi."""
    a, b = _two(key, value, "[min, max]")
    if not (lo <= a < b <= hi):
        raise ConfigError(f"`{key}` = [{a}, {b}] is out of range: it must satisfy {lo} <= min < max <= {hi} {unit}.")
    return a, b


# -- field declarations: the check sits next to the field ------------------------------------------


def setting(
    check: Check | None = None,
    *,
    nullable: bool = False,
    example: str | None = None,
    default: Any = dataclasses.MISSING,
) -> Any:
    """A required setting (the config file gives every default), checked by `check`;
    `nullable`: null is allowed too. `example` completes the message for a value left `???`
    ("pass camera.path=/path/to/frames"). `default`: an optional setting, for a key added after
    runs were recorded without it (their config.yaml then resumes with this value)."""
    if check is not None and nullable:
        inner = check

        def check(key: str, value: Any) -> Any:
            return None if value is None else inner(key, value)

    return dataclasses.field(default=default, metadata={"check": check, "example": example})


def integer(lo: int, hi: int | None = None, *, nullable: bool = False, default: Any = dataclasses.MISSING) -> Any:
    return setting(lambda k, v: check_integer(k, v, lo, hi), nullable=nullable, default=default)


def number(
    lo: float | None = None,
    hi: float | None = None,
    *,
    open_lo: bool = False,
    nullable: bool = False,
    default: Any = dataclasses.MISSING,
) -> Any:
    return setting(lambda k, v: check_number(k, v, lo, hi, open_lo), nullable=nullable, default=default)


def probability() -> Any:
    return number(0.0, 1.0)


def choice(*allowed: str) -> Any:
    return setting(lambda k, v: check_choice(k, v, allowed))


def boolean() -> Any:
    return setting(check_bool)


def text(*, nullable: bool = False) -> Any:
    return setting(check_text, nullable=nullable)


def matching(pattern: str, advice: str) -> Any:
    """A string matching `pattern` in full; `advice` says what is allowed."""
    regex = re.compile(pattern)

    def check(key: str, value: Any) -> str:
        if not isinstance(value, str) or not regex.fullmatch(value):
            raise ConfigError(f"`{key}` = {value!r}: {advice}")
        return value

    return setting(check)


def file_path(example: str, *, nullable: bool = False) -> Any:
    """A file system path; a bare number (`camera.path=2024`, parsed as an int) names one too."""

    def check(key: str, value: Any) -> str:
        if isinstance(value, bool) or not isinstance(value, str | int) or value == "":
            raise ConfigError(f"`{key}` must be a path, got {value!r}: pass {key}={example}.")
        return str(value)

    return setting(check, nullable=nullable, example=example)


def section(settings: type[Settings]) -> Any:
    """A nested section with settings of its own (`asr.source`)."""

    def check(key: str, value: Any) -> Settings:
        if isinstance(value, settings):
            return value
        if not isinstance(value, Mapping):
            raise ConfigError(f"`{key}` must be a section of keys, got {value!r}.")
        return settings.load(value)

    return setting(check)


# -- the base classes -------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Wiring:
    """What a component gets from outside its own config group: passed to every `build`,
    each takes what it needs."""

    seed: int = 0
    envelope: tuple[float, float] = (SCALE_MAX_PCT, DELAY_MAX_S)  # the device's (scale_max_pct, delay_max_s)
    world: Any = None  # exorun.sim.world.SimWorld, where something simulated reads it
    transport: Any = None  # an httpx transport for the VLM clients (tests)
    bandit: Any = None  # the `bandit` group's settings, for the frameworks that learn with it
    participant: str = ""  # the participant's id (`user.id`), for a simulated participant's own voice


@dataclass(frozen=True, kw_only=True)
class Settings:
    """The checked keys of one config section (`SECTION`); subclasses declare the fields."""

    SECTION = ""  # where the section sits in the config: "model", "participant.espeak"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            check = f.metadata.get("check")
            if check is not None:
                object.__setattr__(self, f.name, check(self.key(f.name), getattr(self, f.name)))
        self.check()

    def check(self) -> None:
        """Rules between this section's own fields (each field is checked already)."""

    @classmethod
    def key(cls, name: str) -> str:
        return f"{cls.SECTION}.{name}"

    @classmethod
    def load(cls, values: Mapping[str, Any], unset: Iterable[str] = ()) -> Self:
        """The settings from a section's keys; `unset` names keys the config left `???`.
        An unknown or missing key is refused by name, like a bad value."""
        declared = {f.name: f for f in dataclasses.fields(cls) if f.init}
        for name in values:
            if name not in declared:
                raise ConfigError(
                    f"`{cls.key(name)}` is not a setting of {cls.__qualname__}; its keys are: {', '.join(declared)}."
                )
        unset = set(unset)
        for name, f in declared.items():
            if name in values or f.default is not dataclasses.MISSING:
                continue
            key = cls.key(name)
            if name in unset:
                example = f.metadata.get("example") or "..."
                raise ConfigError(f"`{key}` is required for this {cls.SECTION}: pass {key}={example}.")
            raise ConfigError(f"missing config key `{key}`: add it to the config group or pass {key}=...")
        return cls(**values)

    def build(self, wiring: Wiring) -> Any:
        raise NotImplementedError(f"{type(self).__qualname__} describes a section, it builds nothing")


@dataclass(frozen=True, kw_only=True)
class Option(Settings):
    """One option of a config group (`model=rules`); `kind` names it in records and reports."""

    KIND = ""
    kind: str = ""  # "": the option's own KIND

    def __post_init__(self) -> None:
        if self.kind == "":
            object.__setattr__(self, "kind", self.KIND)
        elif self.kind != self.KIND:
            raise ConfigError(
                f"`{self.key('kind')}` = {self.kind!r}, but `{self.key('_target_')}` "
                f"({type(self).__module__}.{type(self).__qualname__}) builds {self.KIND!r}: choose another "
                f"`{self.SECTION}` option instead of overriding its kind."
            )
        super().__post_init__()

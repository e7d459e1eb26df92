"""`bandit=linucb`: the arms, context and learning rule of F3's two LinUCB bandits, checked
key by key (see `exorun.settings`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from exorun.bandit.arms import MASK_MODES, ArmGrid
from exorun.bandit.context import _FIELDS as CONTEXT_FIELDS
from exorun.bandit.context import ContextEncoder
from exorun.errors import ConfigError
from exorun.safety import DELAY_MAX_S, SCALE_MAX_PCT
from exorun.settings import Settings, check_safe_range, choice, integer, number, setting

CREDITS = ("acted", "both")


def _context(key: str, value: Any) -> tuple[str, ...]:
    if not isinstance(value, Sequence) or isinstance(value, str):
        raise ConfigError(f"`{key}` must be a list of context fields, got {value!r}")
    for name in value:
        if name not in CONTEXT_FIELDS:
            raise ConfigError(f"`{key}` has {name!r}; allowed fields: {', '.join(CONTEXT_FIELDS)}.")
    return tuple(value)


@dataclass(frozen=True, kw_only=True)
class BanditSettings(Settings):
    """Two disjoint LinUCB bandits per participant, one over scale and one over delay."""

    SECTION = "bandit"

    scale_arms: int = integer(2, 301)
    delay_arms: int = integer(2, 301)
    scale_range_pct: tuple[float, float] = setting(lambda k, v: check_safe_range(k, v, SCALE_MAX_PCT, "%"))
    delay_range_s: tuple[float, float] = setting(lambda k, v: check_safe_range(k, v, DELAY_MAX_S, "s"))
    alpha: float = number(0.0, 100.0)
    ridge: float = number(0.0, 1e6, open_lo=True)
    mask: str = choice(*MASK_MODES)
    credit: str = choice(*CREDITS)
    context: tuple[str, ...] = setting(_context)

    def scale_grid(self) -> ArmGrid:
        return ArmGrid(*self.scale_range_pct, self.scale_arms)

    def delay_grid(self) -> ArmGrid:
        return ArmGrid(*self.delay_range_s, self.delay_arms)

    def encoder(self) -> ContextEncoder:
        return ContextEncoder(self.context)

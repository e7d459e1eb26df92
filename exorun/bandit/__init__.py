"""Contextual bandits: disjoint LinUCB and the context encoding F3 feeds it."""

from exorun.bandit.context import ContextEncoder
from exorun.bandit.linucb import LinUCB

__all__ = ["ContextEncoder", "LinUCB"]

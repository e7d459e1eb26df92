"""F3: two disjoint LinUCB bandits per participant (scale, delay) + the feedback loop.

The interpreter's direction only masks arms; the rating alone trains the bandits.

Each bandit proposes the arm of highest UCB score inside the direction mask, drawn uniformly
(seeded by the label) among the arms within 1e-9 of the best: a decision's propensity
(`detail["propensity"]`, `action_probability`) is the product over the acted bandits of
1/|tied arms| (docs/ope.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from exorun.bandit.arms import MASK_MODES, ArmGrid
from exorun.bandit.context import ContextEncoder
from exorun.bandit.linucb import LinUCB
from exorun.bandit.settings import CREDITS, BanditSettings
from exorun.frameworks.base import Decision, FrameworkSettings
from exorun.interpret.schema import Interpretation
from exorun.records.interaction import Interaction
from exorun.settings import Wiring
from exorun.types import Params, keyed_rng

PARAMS = ("scale", "delay")
# A proposed value equals an arm's (or the current one) within this: settings round-trip exactly
# through the records' JSON, so only the arithmetic of the grid is allowed for.
VALUE_TOLERANCE = 1e-9


def acted_parameters(parameters_to_change: str) -> tuple[str, ...]:
    """Which bandits choose (and learn) for a reply; "none" lets both choose unconstrained."""
    if parameters_to_change in ("both", "none"):
        return PARAMS
    return (parameters_to_change,)


class F3Policy:
    def __init__(
        self,
        *,
        scale_grid: ArmGrid,
        delay_grid: ArmGrid,
        encoder: ContextEncoder,
        alpha: float,
        ridge: float,
        mask_mode: str,
        credit: str,
        seed: int,
        loop: bool = True,
        max_iterations: int = 6,
        name: str = "f3",
    ):
        if credit not in CREDITS:
            raise ValueError(f"credit must be one of {CREDITS}, got {credit!r}")
        if mask_mode not in MASK_MODES:
            raise ValueError(f"mask_mode must be one of {MASK_MODES}, got {mask_mode!r}")
        self.name = name
        self.asks_values = False
        self.loop = loop
        self.max_iterations = max_iterations
        self.grids = {"scale": scale_grid, "delay": delay_grid}
        self.encoder = encoder
        self.mask_mode = mask_mode
        self.credit = credit
        self.seed = seed
        self.bandits = {p: LinUCB(g.n, encoder.n_features, alpha=alpha, ridge=ridge) for p, g in self.grids.items()}

    def _credited(self, parameters_to_change: str) -> tuple[str, ...]:
        return PARAMS if self.credit == "both" else acted_parameters(parameters_to_change)

    def rebuild(self, history: Sequence[Interaction]) -> None:
        """Batch refit from every rated record of this participant (any framework that used
        the bandit context; values are mapped to the nearest arm of the current grid)."""
        rows: dict[str, tuple[list, list, list]] = {p: ([], [], []) for p in PARAMS}
        for rec in history:
            if rec.decision.get("no_change"):
                continue  # the bandit did not choose (interpreter fallback)
            x = self.encoder.encode(rec.interpretation)
            value = {"scale": rec.params_after.scale_pct, "delay": rec.params_after.delay_s}
            for p in self._credited(rec.interpretation.parameters_to_change):
                X, arms, rewards = rows[p]
                X.append(x)
                arms.append(self.grids[p].nearest(value[p]))
                rewards.append(rec.reward)
        for p, (X, arms, rewards) in rows.items():
            if X:
                self.bandits[p].fit(np.array(X), np.array(arms), np.array(rewards))
            else:
                self.bandits[p].reset()

    def _choices(self, p: str, x: np.ndarray, direction: str, current: float) -> tuple[np.ndarray, np.ndarray]:
        """(direction mask, the arms tied for the best UCB score inside it) of bandit `p`."""
        mask = self.grids[p].direction_mask(direction, current, self.mask_mode)
        scores = np.where(mask, self.bandits[p].scores(x), -np.inf)
        # Ties within 1e-9: a resumed run (batch refit) and an uninterrupted one (incremental
        # updates) agree to ~1e-12, so both see the same tied set and draw the same arm.
        return mask, np.flatnonzero(scores >= scores.max() - 1e-9)

    def propose(self, interpretation: Interpretation, current: Params, label: str) -> Decision:
        x = self.encoder.encode(interpretation)
        rng = keyed_rng(self.seed, "f3-ties", label)
        values = {"scale": current.scale_pct, "delay": current.delay_s}
        detail: dict[str, Any] = {"arms": {}, "mask_size": {}}
        direction = interpretation.direction
        propensity = 1.0
        for p in acted_parameters(interpretation.parameters_to_change):
            mask, best = self._choices(p, x, direction, values[p])
            arm = int(rng.choice(best))  # seeded tie-break: a cold bandit must still move
            values[p] = float(self.grids[p].values[arm])
            detail["arms"][p] = arm
            detail["mask_size"][p] = int(mask.sum())
            propensity /= len(best)  # the uniform draw among the tied arms, independently per bandit
        detail["propensity"] = propensity
        return Decision(Params(values["scale"], values["delay"]), detail)

    def action_probability(
        self, interpretation: Interpretation, current: Params, label: str, proposed: Params
    ) -> float:
        """P(`propose` returns `proposed`): per acted bandit 1/|tied arms| when the proposed value
        is one of the tied arms' values (within 1e-9), else 0; a parameter no bandit acts on must
        keep its current value. The product over the bandits (their draws are independent)."""
        x = self.encoder.encode(interpretation)
        now = {"scale": current.scale_pct, "delay": current.delay_s}
        asked = {"scale": proposed.scale_pct, "delay": proposed.delay_s}
        acted = acted_parameters(interpretation.parameters_to_change)
        probability = 1.0
        for p in PARAMS:
            if p not in acted:
                if abs(asked[p] - now[p]) > VALUE_TOLERANCE:
                    return 0.0
                continue
            _, best = self._choices(p, x, interpretation.direction, now[p])
            if not np.any(np.abs(self.grids[p].values[best] - asked[p]) <= VALUE_TOLERANCE):
                return 0.0
            probability /= len(best)
        return probability

    def exemplar(self, task: str) -> None:
        return None

    def learn(self, record: Interaction) -> None:
        x = self.encoder.encode(record.interpretation)
        value = {"scale": record.params_after.scale_pct, "delay": record.params_after.delay_s}
        for p in self._credited(record.interpretation.parameters_to_change):
            self.bandits[p].update(x, self.grids[p].nearest(value[p]), record.reward)


@dataclass(frozen=True, kw_only=True)
class F3Settings(FrameworkSettings):
    """`framework=f3|f3_single`: the `bandit` group's LinUCB bandits choose; the loop iterates."""

    KIND = "bandit"
    POLICY: ClassVar[type[F3Policy]] = F3Policy

    def build(self, wiring: Wiring) -> F3Policy:
        b: BanditSettings | None = wiring.bandit
        if b is None:
            raise ValueError("F3 learns with the `bandit` group: pass its settings as Wiring.bandit")
        return self.POLICY(
            scale_grid=b.scale_grid(),
            delay_grid=b.delay_grid(),
            encoder=b.encoder(),
            alpha=b.alpha,
            ridge=b.ridge,
            mask_mode=b.mask,
            credit=b.credit,
            seed=wiring.seed,
            loop=self.loop,
            max_iterations=self.max_iterations,
            name=self.name,
        )


class RandomInMaskPolicy(F3Policy):
    """The no-learning control for F3: the same arms, the same direction mask, the same loop, but
    bandits that never learn, so every choice is a seeded uniform draw inside the mask (a cold
    LinUCB scores all arms alike). A trend it shows across laps needs no learning: it comes from
    the protocol (settings carried between tasks, episodes opened only below 5) or the simulator."""

    def rebuild(self, history: Sequence[Interaction]) -> None:
        for bandit in self.bandits.values():
            bandit.reset()

    # Its bandits stay cold, so every arm of the mask ties: `propose` records and
    # `action_probability` returns 1/|mask| per acted parameter (the product over them).

    def learn(self, record: Interaction) -> None:
        return None


@dataclass(frozen=True, kw_only=True)
class RandomInMaskSettings(F3Settings):
    """`framework=random_mask`: F3 without learning (`RandomInMaskPolicy`), a control for F3."""

    POLICY: ClassVar[type[F3Policy]] = RandomInMaskPolicy

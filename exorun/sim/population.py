"""The population model behind `cohort=N`: simulated participants whose hidden preferences,
trunk tilt and perception vary around the thesis's three profiles. Synthetic."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from exorun.safety import DELAY_MAX_S, SCALE_MAX_PCT
from exorun.types import keyed_rng


def draw_user(base_user: Mapping[str, Any], index: int, seed: int, population: Mapping[str, Any]) -> dict:
    """Participant `index` of the cohort: a jittered copy of its profile (a plain dict)."""
    rng = keyed_rng(seed, "cohort", index)
    user = _deepcopy(base_user)
    user["id"] = f"c{index + 1:03d}"
    user["description"] = f"cohort draw {index + 1} around profile {base_user['id']} (synthetic)"
    for pref in user["preferences"].values():
        scale_pct = pref["scale_pct"] + rng.normal(0, population["scale_sd_pct"])
        pref["scale_pct"] = float(np.clip(scale_pct, 0, SCALE_MAX_PCT))
        pref["delay_s"] = float(np.clip(pref["delay_s"] + rng.normal(0, population["delay_sd_s"]), 0, DELAY_MAX_S))
    user["body"]["resting_tilt_deg"] = float(
        user["body"]["resting_tilt_deg"] + rng.normal(0, population["tilt_sd_deg"])
    )
    cv = population["weight_cv"]
    for key in ("scale_weight_per_pct", "delay_weight_per_s"):
        user["perception"][key] = float(user["perception"][key] * np.exp(rng.normal(0, cv)))
    return user


def _deepcopy(d: Any) -> Any:
    if isinstance(d, Mapping):
        return {k: _deepcopy(v) for k, v in d.items()}
    if isinstance(d, list):
        return [_deepcopy(v) for v in d]
    return d

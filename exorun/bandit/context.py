"""One-hot context vector for the bandits: bias + task + grade + exertion (thesis §3.6.8)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from exorun.interpret.schema import ENVIRONMENTS, EXERTIONS, GRADES, TASKS, Interpretation

_FIELDS: dict[str, tuple[str, tuple[str, ...]]] = {
    "task": ("locomotion_task", TASKS),
    "grade": ("terrain_grade", GRADES),
    "exertion": ("exertion_demand", EXERTIONS),
    "environment": ("environment", ENVIRONMENTS),
}


class ContextEncoder:
    """Maps an interpretation to a fixed-length one-hot feature vector."""

    def __init__(self, fields: Sequence[str] = ("task", "grade", "exertion")):
        unknown = [f for f in fields if f not in _FIELDS]
        if unknown:
            raise ValueError(f"unknown context field(s) {unknown}; allowed: {sorted(_FIELDS)}")
        self.fields = tuple(fields)
        self.names = ["bias"]
        self._offsets: list[tuple[str, dict[str, int]]] = []
        for field in self.fields:
            key, values = _FIELDS[field]
            start = len(self.names)
            self._offsets.append((key, {v: start + i for i, v in enumerate(values)}))
            self.names += [f"{field}={v}" for v in values]
        self.n_features = len(self.names)

    def encode(self, interpretation: Interpretation) -> NDArray[np.float64]:
        x = np.zeros(self.n_features)
        x[0] = 1.0
        for key, index in self._offsets:
            x[index[str(getattr(interpretation, key))]] = 1.0
        return x

"""The intent head: a multinomial logistic regression over the sentence embedding, seven classes
(scale±, delay±, both±, none). Trained on development data only by `scripts/train_nlp_head.py`,
shipped as `intent_head.json` (weights and a provenance header). Numpy only at run time."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exorun.errors import ConfigError

HEAD_FILE = Path(__file__).with_name("intent_head.json")
# The seven readings the schema can express with one direction: (parameters_to_change, direction).
CLASSES: tuple[tuple[str, str], ...] = (
    ("scale", "increase"),
    ("scale", "decrease"),
    ("delay", "increase"),
    ("delay", "decrease"),
    ("both", "increase"),
    ("both", "decrease"),
    ("none", "none"),
)


def class_name(parameters: str, direction: str) -> str:
    return f"{parameters}:{direction}"


@dataclass(frozen=True)
class IntentHead:
    weights: np.ndarray  # (classes, 384)
    bias: np.ndarray  # (classes,)
    classes: tuple[tuple[str, str], ...]
    provenance: dict[str, Any]

    def probabilities(self, embedding: np.ndarray) -> dict[tuple[str, str], float]:
        """Softmax over the classes, rounded to 4 places so a record never shows float noise."""
        logits = self.weights @ embedding + self.bias
        e = np.exp(logits - logits.max())
        p = e / e.sum()
        return {c: round(float(v), 4) for c, v in zip(self.classes, p, strict=True)}

    def to_json(self) -> dict[str, Any]:
        return {
            "provenance": self.provenance,
            "classes": [class_name(*c) for c in self.classes],
            "bias": [round(float(v), 6) for v in self.bias],
            "weights": [[round(float(v), 6) for v in row] for row in self.weights],
        }


def load_head(path: Path = HEAD_FILE) -> IntentHead:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise ConfigError(f"the intent head {path} is missing or damaged: run scripts/train_nlp_head.py") from e
    classes = tuple(tuple(c.split(":")) for c in data["classes"])
    weights, bias = np.asarray(data["weights"], dtype=np.float64), np.asarray(data["bias"], dtype=np.float64)
    if set(classes) != set(CLASSES) or weights.shape != (len(classes), 384) or bias.shape != (len(classes),):
        raise ConfigError(f"the intent head {path} does not hold the seven classes over 384-d embeddings")
    return IntentHead(weights, bias, classes, data["provenance"])  # type: ignore[arg-type]

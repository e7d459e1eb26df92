"""`model=noisy_rules`: the rules interpreter with the VLM failure modes the thesis saw,
injected at configurable rates so their effect on each framework can be studied offline.

- freeze (F1/F2, thesis §6.1: 13.8 % of F1 interactions): names a change but proposes the
  current values;
- IMU ignored: the task is read from the frame alone — stairs with a random ascent/descent,
  ramps mistaken for level ground (thesis Fig 3.3: visually confusing frames);
- ascent/descent confusion: the sign of the gradient is flipped.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from exorun.interpret.base import InterpreterInput, InterpreterOutput
from exorun.interpret.rules import RulesInterpreter, RulesSettings
from exorun.interpret.schema import validate_interpretation
from exorun.settings import Wiring, probability
from exorun.types import keyed_rng

_FLIP = {
    "ramp_ascent": "ramp_descent",
    "ramp_descent": "ramp_ascent",
    "stair_ascent": "stair_descent",
    "stair_descent": "stair_ascent",
}


class NoisyRulesInterpreter:
    name = "noisy_rules"

    def __init__(
        self,
        base: RulesInterpreter,
        *,
        seed: int,
        freeze_rate: float,
        ignore_imu_rate: float,
        flip_rate: float,
    ):
        self.base = base
        self.seed = seed
        self.freeze_rate = freeze_rate
        self.ignore_imu_rate = ignore_imu_rate
        self.flip_rate = flip_rate

    def check(self) -> None:
        """Offline: nothing to reach."""

    def interpret(self, request: InterpreterInput) -> InterpreterOutput:
        rng = keyed_rng(self.seed, "noisy", request.key, request.transcript)
        notes = []
        if rng.random() < self.ignore_imu_rate:
            # Vision only: no gradient sign, no ramp cue; stairs get a coin-flip direction.
            pitch = float(rng.choice([-6.0, 6.0]))
            out = self.base.interpret(dataclasses.replace(request, pelvis_pitch_deg=0.0))
            if out.interpretation.locomotion_task.startswith("stair"):
                out = self.base.interpret(dataclasses.replace(request, pelvis_pitch_deg=pitch))
            notes.append("injected: IMU ignored")
        else:
            out = self.base.interpret(request)
        reply = out.interpretation.to_dict()
        if rng.random() < self.flip_rate and reply["locomotion_task"] in _FLIP:
            reply["locomotion_task"] = _FLIP[reply["locomotion_task"]]
            notes.append("injected: ascent/descent flipped")
        if request.ask_values and reply["parameters_to_change"] != "none" and rng.random() < self.freeze_rate:
            reply["scale_pct"], reply["delay_s"] = request.current.scale_pct, request.current.delay_s
            notes.append("injected: freeze")
        return InterpreterOutput(validate_interpretation(reply), out.latency_s, (*out.notes, *notes))


@dataclass(frozen=True, kw_only=True)
class NoisyRulesSettings(RulesSettings):
    """`model=noisy_rules`: the rules' thresholds plus the rate of each injected failure."""

    KIND = "noisy_rules"

    freeze_rate: float = probability()
    ignore_imu_rate: float = probability()
    flip_rate: float = probability()

    def build(self, wiring: Wiring) -> NoisyRulesInterpreter:
        return NoisyRulesInterpreter(
            self.rules(),
            seed=wiring.seed,
            freeze_rate=self.freeze_rate,
            ignore_imu_rate=self.ignore_imu_rate,
            flip_rate=self.flip_rate,
        )

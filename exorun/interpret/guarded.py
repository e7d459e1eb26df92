"""A VLM interpreter with guardrails: every reply is parsed and validated against the
schema; an invalid one is re-asked once with the validation errors; then a configured
fallback answers. Out-of-range values are clamped and flagged. Nothing unvalidated leaves.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any, Protocol

from exorun.errors import InterpreterError
from exorun.interpret.base import InterpreterInput, InterpreterOutput
from exorun.interpret.clients import ChatReply, Message
from exorun.interpret.prompts import PROMPT_VERSION, reask_prompt, reply_schema, system_prompt, user_prompt
from exorun.interpret.rules import RulesInterpreter
from exorun.interpret.schema import Interpretation, schema_errors, validate_interpretation
from exorun.perception.jpeg import jpeg_base64
from exorun.safety import DELAY_MAX_S, SCALE_MAX_PCT

FALLBACKS = ("rules", "no_change")


class ChatClient(Protocol):
    name: str
    model: str

    def check(self) -> None: ...
    def warm_up(self) -> None: ...
    def chat(self, messages: list[Message], schema: dict[str, Any]) -> ChatReply: ...


def parse_reply(content: str, ask_values: bool) -> tuple[dict[str, Any] | None, list[str]]:
    """(reply, errors): the JSON object in `content` and its schema violations."""
    text = content.strip()
    if text.startswith("```"):  # models like to fence JSON even when told not to
        text = text.strip("`").removeprefix("json").strip()
    try:
        reply = json.loads(text, parse_constant=_reject_constant)
    except ValueError as exc:
        return None, [f"not valid JSON ({exc})"]
    if not isinstance(reply, dict):
        return None, ["the reply must be a JSON object"]
    errors = schema_errors(reply)
    if ask_values:
        for key in ("scale_pct", "delay_s"):
            value = reply.get(key)
            if isinstance(value, bool) or not isinstance(value, int | float):
                errors.append(f"{key}: a number is required")
    return reply, errors


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number")


def clamp_values(
    reply: dict[str, Any], scale_range_pct: tuple[float, float], delay_range_s: tuple[float, float]
) -> tuple[dict[str, Any], list[str]]:
    """Clamp proposed values into the safe ranges; name each clamped one (an unsafe suggestion)."""
    out = dict(reply)
    unsafe = []
    for key, (lo, hi) in (("scale_pct", scale_range_pct), ("delay_s", delay_range_s)):
        value = out.get(key)
        if value is None:
            continue
        value = float(value)
        if not math.isfinite(value) or value < lo or value > hi:
            unsafe.append(f"{key}={value!r} outside [{lo}, {hi}]")
            out[key] = lo if not math.isfinite(value) else min(hi, max(lo, value))
    return out, unsafe


class VlmInterpreter:
    def __init__(
        self,
        client: ChatClient,
        rules: RulesInterpreter,
        *,
        fallback: str = "rules",
        image_max_side: int = 448,
        jpeg_quality: int = 85,
        scale_range_pct: tuple[float, float] = (0.0, SCALE_MAX_PCT),
        delay_range_s: tuple[float, float] = (0.0, DELAY_MAX_S),
        warm_up: bool = True,
    ):
        if fallback not in FALLBACKS:
            raise ValueError(f"fallback must be one of {FALLBACKS}")
        self.client = client
        self.name = client.name
        self.rules = rules
        self.fallback = fallback
        self.image_max_side = image_max_side
        self.jpeg_quality = jpeg_quality
        self.ranges = (scale_range_pct, delay_range_s)
        self._warm_up = warm_up

    def check(self) -> None:
        """Before any session state is written: the server answers and has the model."""
        self.client.check()
        if self._warm_up:
            self.client.warm_up()

    def interpret(self, request: InterpreterInput) -> InterpreterOutput:
        t0 = time.perf_counter()
        meta: dict[str, Any] = {
            "name": self.name,
            "model": self.client.model,
            "prompt_version": PROMPT_VERSION,
            "attempts": 0,
            "fallback": None,
            "unsafe": [],
            "errors": [],
            "server_s": {},
            "tokens": {},
        }
        image = None if request.frame is None else jpeg_base64(request.frame, self.image_max_side, self.jpeg_quality)
        t_img = time.perf_counter()
        meta["image_encode_s"] = round(t_img - t0, 6)
        messages = [
            Message("system", system_prompt(request.current, request.ask_values, request.exemplar, *self.ranges)),
            Message("user", user_prompt(request.transcript, request.pelvis_pitch_deg, image is not None), image),
        ]
        schema = reply_schema(request.ask_values)
        for _ in range(2):  # the first ask and one re-ask carrying the validation errors
            try:
                reply = self.client.chat(messages, schema)
            except InterpreterError as exc:
                meta["errors"].append(str(exc))
                break
            meta["attempts"] += 1
            meta["retries"] = meta.get("retries", 0) + reply.retries
            for k, v in reply.server_s.items():
                meta["server_s"][k] = meta["server_s"].get(k, 0.0) + v
            for k, n in reply.tokens.items():  # summed over the ask and a re-ask, like server_s
                meta["tokens"][k] = meta["tokens"].get(k, 0) + n
            meta["wall_s"] = meta.get("wall_s", 0.0) + reply.wall_s
            parsed, errors = parse_reply(reply.content, request.ask_values)
            if not errors and parsed is not None:
                clamped, unsafe = clamp_values(parsed, *self.ranges)
                meta["unsafe"] = unsafe
                interpretation = validate_interpretation(clamped)
                return InterpreterOutput(interpretation, time.perf_counter() - t0, tuple(unsafe), meta)
            meta["errors"].append("; ".join(errors))
            messages = [
                *messages,
                Message("assistant", reply.content[:2000]),
                Message("user", reask_prompt(errors)),
            ]
        return self._fallback(request, meta, t0)

    def _fallback(self, request: InterpreterInput, meta: dict[str, Any], t0: float) -> InterpreterOutput:
        meta["fallback"] = self.fallback
        out = self.rules.interpret(request)
        if self.fallback == "rules":
            notice = "VLM gave no valid reply; the offline rules interpreted this feedback"
            return InterpreterOutput(out.interpretation, time.perf_counter() - t0, (notice,), meta)
        context = out.interpretation.to_dict()
        context.update(parameters_to_change="none", direction="none", scale_pct=None, delay_s=None)
        context = {k: v for k, v in context.items() if v is not None}
        notice = "VLM gave no valid reply; parameters left unchanged — ask the participant to repeat"
        return InterpreterOutput(Interpretation(**context), time.perf_counter() - t0, (notice,), meta, no_change=True)

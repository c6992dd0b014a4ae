"""Parse the video-analysis answer: a JSON list of {"start": s, "end": e} in whole seconds.

Models wrap JSON in code fences and prose, so the parser looks for the first JSON array
that decodes, then validates every interval. Every failure quotes the response, because
the only way to fix a bad answer is to see it.
"""

from __future__ import annotations

import json
import math
import re

from ..errors import VLMError

_QUOTE_CHARS = 400
_MAX_STARTS = 50  # bracket positions tried (bounds the scan on long answers)


def quote(text: str, limit: int = _QUOTE_CHARS) -> str:
    """The response as shown in error messages (shortened in the middle when long)."""
    t = text if len(text) <= limit else text[: limit // 2] + " [...] " + text[-limit // 2:]
    return json.dumps(t)


def _candidates(text: str) -> list[str]:
    """Fenced blocks first (```json / ```), then every '[' ... ']' span in the text."""
    out = re.findall(r"```[ \t]*(?:json)?[ \t]*\n?(.*?)```", text, flags=re.S | re.I)
    starts = [m.start() for m in re.finditer(r"\[", text)][:_MAX_STARTS]
    for s in starts:
        depth = 0
        for i in range(s, len(text)):
            if text[i] == "[":
                depth += 1
            elif text[i] == "]":
                depth -= 1
                if depth == 0:
                    out.append(text[s: i + 1])
                    break
    return out


def _decode_list(text: str) -> list:
    for cand in _candidates(text):
        try:
            value = json.loads(cand.strip())
        except json.JSONDecodeError:
            continue
        if isinstance(value, list):
            return value
    raise VLMError(f"video analysis answer contains no JSON list of intervals: {quote(text)}")


def _as_int(value: object, key: str, i: int, text: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise VLMError(f"interval {i}: {key}={value!r} is not a number of seconds: {quote(text)}")
    if float(value) != int(value):
        raise VLMError(f"interval {i}: {key}={value!r} is not a whole number of seconds "
                       f"(the prompt asks for int seconds): {quote(text)}")
    return int(value)


def parse_intervals(text: str, duration: float) -> list[tuple[int, int]]:
    """Validated, sorted, merged ``(start, end)`` seconds with ``0 <= start < end <= ceil(duration)``."""
    if not text or not text.strip():
        raise VLMError("video analysis answer is empty")
    items = _decode_list(text)
    limit = math.ceil(duration)
    out = []
    for i, item in enumerate(items):
        if not isinstance(item, dict) or "start" not in item or "end" not in item:
            raise VLMError(f"interval {i} is {item!r}; expected {{\"start\": s, \"end\": e}}: {quote(text)}")
        s, e = _as_int(item["start"], "start", i, text), _as_int(item["end"], "end", i, text)
        if not s < e:
            raise VLMError(f"interval {i}: start={s} is not before end={e}: {quote(text)}")
        if s < 0 or e > limit:
            raise VLMError(f"interval {i}: [{s}, {e}] s is outside the video (0..{limit} s): {quote(text)}")
        out.append((s, e))
    return merge(out)


def merge(intervals: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Sort and merge overlapping or touching intervals."""
    merged: list[tuple[int, int]] = []
    for s, e in sorted(intervals):
        if merged and s <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], e))
        else:
            merged.append((s, e))
    return merged

"""The default backend: no network, answers shipped with the package.

Constraint programs come from ``hybridgen/constraints/bundled/<family>.py.txt`` (labelled
as bundled answers); video analysis is answered from the demo's own physics by
``hybridgen.segmentation`` instead of a model, so this backend refuses that purpose.
"""

from __future__ import annotations

from ..constraints.bundled import available_families, bundled_program_text
from ..errors import ConfigError, ConstraintError, VLMError
from .backend import Failure, VLMBackend, VLMRequest, VLMResponse

MODEL = "bundled"


class OfflineBackend(VLMBackend):
    name = "offline"

    def __init__(self, model: str | None = None, **kwargs):
        if model not in (None, MODEL):
            raise ConfigError(f"the offline backend has one model, {MODEL!r}; got --model {model!r}")
        kwargs.pop("cache", None)  # nothing to record: answers are files in the package
        super().__init__(MODEL, cache=None, **kwargs)

    @property
    def offline(self) -> bool:
        return True

    def ask(self, request: VLMRequest) -> VLMResponse:
        if request.purpose == "video_analysis":
            raise VLMError("the offline backend does not watch videos; offline labels come from the demo's physics "
                           "(hybridgen.segmentation.label_from_physics)")
        if not request.task:
            raise VLMError("the offline backend needs the task name to pick its bundled answer")
        try:
            code = bundled_program_text(request.task)
        except ConstraintError as exc:
            raise VLMError(f"offline backend: {exc}; bundled families: {', '.join(available_families())}") from None
        return VLMResponse(f"```python\n{code}```\n", self.name, self.model)

    def _send(self, request: VLMRequest) -> str:  # pragma: no cover - ask() never sends
        raise VLMError("the offline backend sends no requests")

    def _classify(self, exc: Exception) -> Failure:  # pragma: no cover
        return Failure(False, VLMError(str(exc)))

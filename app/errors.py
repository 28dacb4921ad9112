"""Error responses that cannot fail themselves (issue 5: hostile input never gets a 5xx).

FastAPI's default 422 handler echoes the offending input, and Starlette encodes JSON as UTF-8 without
escaping: an input holding a lone surrogate (``"\\ud800"`` is valid JSON) makes the *error response* raise
``UnicodeEncodeError``, a 500; one holding ``Infinity`` cannot be written as strict JSON. These responses
escape everything outside ASCII and write non-finite numbers as strings instead.
"""

from __future__ import annotations

import json
import math
from typing import Any

from fastapi import Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse


class AsciiJSONResponse(JSONResponse):
    """JSON with every non-ASCII character escaped (``\\uXXXX``), so any string encodes."""

    def render(self, content: Any) -> bytes:
        return json.dumps(_finite(content), ensure_ascii=True, allow_nan=False, separators=(",", ":"),
                          default=str).encode("ascii")


def _finite(value: Any) -> Any:
    """``value`` with NaN and infinities (echoed inputs) written as strings: strict JSON has no such numbers."""
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


async def validation_error(_request: Request, exc: RequestValidationError) -> AsciiJSONResponse:
    """FastAPI's 422 body (``{"detail": [errors]}``), rendered safely."""
    return AsciiJSONResponse({"detail": jsonable_encoder(exc.errors(), custom_encoder={bytes: lambda b: b.decode("utf-8", "replace")})},
                             status_code=422)

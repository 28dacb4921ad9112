"""Files sent as downloads: a service's :class:`~app.services.types.Download` as an attachment response."""

from __future__ import annotations

from fastapi.responses import Response

from ..services.types import Download


def attachment(file: Download) -> Response:
    """``file`` with the headers that make a browser save it under its name."""
    return Response(
        file.body,
        media_type=file.media_type,
        headers={"Content-Disposition": f'attachment; filename="{file.filename}"'},
    )

"""How the service's typed errors become HTTP answers: one status per error type, the message as detail."""

from __future__ import annotations

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from alignav.models.errors import AlignavError, BagError, DatasetError, ModelError, ProfileError
from alignav.models.utility import RankingError
from alignav.store.errors import (
    BadInput,
    Conflict,
    InvalidRequest,
    NotFound,
    Overloaded,
    PreconditionFailed,
    PreconditionRequired,
    QueueUnavailable,
    Superseded,
    TooLarge,
    UnsupportedMedia,
)

MAX_DETAIL_CHARS = 2000
STATUS: list[tuple[type, int]] = [
    (NotFound, 404), (Conflict, 409), (PreconditionFailed, 412), (PreconditionRequired, 428), (TooLarge, 413), (UnsupportedMedia, 415),
    (BadInput, 400), (BagError, 400), (InvalidRequest, 422), (RankingError, 422), (ProfileError, 422),
    (QueueUnavailable, 503), (Overloaded, 503), (Superseded, 409), (DatasetError, 409), (ModelError, 409),
]


def status_of(err: AlignavError) -> int:
    for cls, code in STATUS:
        if isinstance(err, cls):
            return code
    return 400


async def alignav_error_handler(_: Request, err: AlignavError) -> JSONResponse:
    code = status_of(err)
    headers = {"Retry-After": "1" if isinstance(err, Overloaded) else "5"} if code == 503 else None
    detail = str(err)
    if len(detail) > MAX_DETAIL_CHARS:  # a message quoting user input never echoes all of it
        detail = detail[:MAX_DETAIL_CHARS] + "..."
    return JSONResponse({"detail": detail, "error": err.__class__.__name__}, status_code=code, headers=headers)


async def validation_error_handler(_: Request, err: RequestValidationError) -> JSONResponse:
    """422 naming each bad field. The offending input is left out: it may be NaN, which JSON cannot carry."""
    detail = [{"loc": list(e.get("loc", ())), "msg": e.get("msg", ""), "type": e.get("type", "")} for e in err.errors()]
    return JSONResponse({"detail": detail}, status_code=422)

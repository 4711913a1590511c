"""Domain errors (raised by `storage` and `fitting`) turned into HTTP answers at the edge.

Every answer says what was wrong in words, and for lifecycle and ordering conflicts carries
what the client needs to recover: the session's state, or the iteration expected next.
"""

from typing import Any

from fastapi import FastAPI, Request, status
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

import storage
from backend.fitting import InvalidDecision, InvalidSettings

_STATUS = {
    storage.NotFound: status.HTTP_404_NOT_FOUND,
    storage.AlreadyExists: status.HTTP_409_CONFLICT,
    storage.PatientHasSessions: status.HTTP_409_CONFLICT,
    storage.WrongState: status.HTTP_409_CONFLICT,
    storage.IterationOutOfOrder: status.HTTP_409_CONFLICT,
    storage.DuplicateIteration: status.HTTP_409_CONFLICT,
    storage.AnotherSessionLive: status.HTTP_409_CONFLICT,
    storage.AlreadyDecided: status.HTTP_409_CONFLICT,
    InvalidSettings: status.HTTP_422_UNPROCESSABLE_CONTENT,
    InvalidDecision: status.HTTP_422_UNPROCESSABLE_CONTENT,
}


def domain_error_body(error: Exception) -> tuple[int, dict[str, Any]]:
    body: dict[str, Any] = {"detail": str(error)}
    if isinstance(error, storage.WrongState):
        body["state"] = str(error.state)
    if isinstance(error, storage.IterationOutOfOrder):
        body["expected_iteration"] = error.expected
    if isinstance(error, storage.AnotherSessionLive):
        body["other_session_id"] = error.other_session_id
    code = next((c for kind, c in _STATUS.items() if isinstance(error, kind)), 400)
    return code, body


async def _handle(request: Request, error: Exception) -> JSONResponse:
    code, body = domain_error_body(error)
    return JSONResponse(body, status_code=code)


async def _invalid_request(request: Request, error: RequestValidationError) -> JSONResponse:
    """422 naming each field and its problem; the offending input is not echoed back (it may
    be a NaN, which JSON cannot carry, or a password)."""
    detail = [{"loc": list(e["loc"]), "msg": e["msg"], "type": e["type"]} for e in error.errors()]
    return JSONResponse({"detail": detail}, status_code=status.HTTP_422_UNPROCESSABLE_CONTENT)


def install(app: FastAPI) -> None:
    for kind in _STATUS:
        app.add_exception_handler(kind, _handle)
    app.add_exception_handler(RequestValidationError, _invalid_request)

"""Every refusal the API gives, in one shape: ``{"code", "detail", …}``.

`code` is stable and machine-readable (clients switch on it); `detail` says what was wrong
in words, for people and logs, and may be reworded at any time. Lifecycle and ordering
conflicts also carry what the client needs to recover: the session's state, or the
iteration expected next. Domain errors (raised by `storage` and `backend.live.errors`, which
know nothing of HTTP) get their status and code here; the routes raise `ApiError`. Every code
is an `ErrorCode` (`backend.contracts`).
Storage that cannot answer now (SQLite locked past its busy timeout, a full disk, PostgreSQL
unreachable) is a 503 with ``Retry-After`` (code ``storage-unavailable``): nothing was
changed, the same request may succeed.
"""

import logging
from typing import Any

from fastapi import FastAPI, HTTPException, Request, WebSocket, status
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeout
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

import storage
from backend.contracts import CloseCode, ErrorCode
from backend.live.errors import InvalidDecision, InvalidRange, InvalidSettings, NeedsOverride

log = logging.getLogger(__name__)

STORAGE_RETRY_AFTER_S = 5
STORAGE_UNAVAILABLE = (OperationalError, PoolTimeout)
"""What the database raises when it cannot answer now, whatever the request."""

_DOMAIN: dict[type[Exception], tuple[int, ErrorCode]] = {
    storage.NotFound: (status.HTTP_404_NOT_FOUND, ErrorCode.not_found),
    storage.AlreadyExists: (status.HTTP_409_CONFLICT, ErrorCode.already_exists),
    storage.PatientHasSessions: (status.HTTP_409_CONFLICT, ErrorCode.patient_has_sessions),
    storage.WrongState: (status.HTTP_409_CONFLICT, ErrorCode.wrong_state),
    storage.IterationOutOfOrder: (status.HTTP_409_CONFLICT, ErrorCode.iteration_out_of_order),
    storage.DuplicateIteration: (status.HTTP_409_CONFLICT, ErrorCode.duplicate_iteration),
    storage.AnotherSessionLive: (status.HTTP_409_CONFLICT, ErrorCode.another_session_live),
    storage.AlreadyDecided: (status.HTTP_409_CONFLICT, ErrorCode.already_decided),
    storage.NotAccepted: (status.HTTP_409_CONFLICT, ErrorCode.not_accepted),
    storage.Superseded: (status.HTTP_409_CONFLICT, ErrorCode.superseded),
    storage.NoProsthesis: (status.HTTP_409_CONFLICT, ErrorCode.no_prosthesis),
    storage.WrongProsthesis: (status.HTTP_409_CONFLICT, ErrorCode.wrong_prosthesis),
    NeedsOverride: (status.HTTP_409_CONFLICT, ErrorCode.needs_override),
    storage.Archived: (status.HTTP_409_CONFLICT, ErrorCode.archived),
    storage.NotArchived: (status.HTTP_409_CONFLICT, ErrorCode.not_archived),
    storage.PatientHasLiveSession: (status.HTTP_409_CONFLICT, ErrorCode.session_live),
    storage.TooManyNotes: (status.HTTP_409_CONFLICT, ErrorCode.too_many_notes),
    InvalidSettings: (status.HTTP_422_UNPROCESSABLE_CONTENT, ErrorCode.invalid_settings),
    InvalidDecision: (status.HTTP_422_UNPROCESSABLE_CONTENT, ErrorCode.invalid_decision),
    InvalidRange: (status.HTTP_422_UNPROCESSABLE_CONTENT, ErrorCode.invalid_range),
}

_BY_STATUS = {
    status.HTTP_401_UNAUTHORIZED: ErrorCode.not_signed_in,
    status.HTTP_403_FORBIDDEN: ErrorCode.forbidden,
    status.HTTP_404_NOT_FOUND: ErrorCode.not_found,
    status.HTTP_405_METHOD_NOT_ALLOWED: ErrorCode.method_not_allowed,
}
"""Codes of the refusals FastAPI and Starlette raise themselves (no route, no token)."""


class ApiError(HTTPException):
    """A refusal raised by a route, with its stable `code` and any extra fields."""

    def __init__(
        self,
        status_code: int,
        code: ErrorCode,
        detail: str,
        headers: dict[str, str] | None = None,
        **extra: Any,
    ) -> None:
        super().__init__(status_code, detail, headers)
        self.code = code
        self.extra = extra


def encodable(value: Any) -> Any:
    """`value` with every string encodable as UTF-8: a lone surrogate (valid in a JSON
    string, not in UTF-8) echoed from the input is written as its escape, ``\\ud800``."""
    if isinstance(value, str):
        return value.encode("utf-8", "backslashreplace").decode("utf-8")
    if isinstance(value, dict):
        return {encodable(k): encodable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [encodable(v) for v in value]
    return value


def error_body(error: Exception) -> tuple[int, dict[str, Any]]:
    """(HTTP status, body) of a domain error or an HTTP refusal; the WebSocket routes send
    the same body in their error messages."""
    status_code, body = _error_body(error)
    return status_code, encodable(body)


def _error_body(error: Exception) -> tuple[int, dict[str, Any]]:
    if isinstance(error, StarletteHTTPException):
        code = getattr(error, "code", None) or _BY_STATUS.get(error.status_code, ErrorCode.refused)
        return error.status_code, {
            "code": code,
            "detail": error.detail,
            **getattr(error, "extra", {}),
        }
    status_code, code = next(
        (answer for kind, answer in _DOMAIN.items() if isinstance(error, kind)),
        (status.HTTP_400_BAD_REQUEST, ErrorCode.refused),
    )
    body: dict[str, Any] = {"code": code, "detail": str(error)}
    if isinstance(error, storage.NotFound):
        body["kind"] = error.kind
    if isinstance(error, storage.WrongState):
        body["state"] = str(error.state)
    if isinstance(error, storage.IterationOutOfOrder):
        body["expected_iteration"] = error.expected
    if isinstance(error, storage.AnotherSessionLive | storage.PatientHasLiveSession):
        body["other_session_id"] = error.other_session_id
    return status_code, body


async def _handle(request: Request, error: Exception) -> JSONResponse:
    status_code, body = error_body(error)
    headers = getattr(error, "headers", None)
    if status_code == status.HTTP_405_METHOD_NOT_ALLOWED and request.url.path.startswith("/api/"):
        headers = {**(headers or {}), "Allow": _allowed_methods(request)}
    return JSONResponse(body, status_code=status_code, headers=headers)


def _allowed_methods(request: Request) -> str:
    """Every method some route takes at this path (Starlette names only the first route's)."""
    routes = request.app.router.routes
    return ", ".join(
        method
        for method in ("GET", "HEAD", "POST", "PUT", "PATCH", "DELETE")
        if any(r.matches({**request.scope, "method": method})[0] == Match.FULL for r in routes)
    )


async def _invalid_request(request: Request, error: RequestValidationError) -> JSONResponse:
    """422 naming each field and its problem; the offending input is not echoed back (it may
    be a NaN, which JSON cannot carry, or a password)."""
    detail = [{"loc": list(e["loc"]), "msg": e["msg"], "type": e["type"]} for e in error.errors()]
    return JSONResponse(
        {"code": ErrorCode.invalid_input, "detail": encodable(detail)},
        status_code=status.HTTP_422_UNPROCESSABLE_CONTENT,
    )


def storage_unavailable(error: Exception) -> dict[str, Any]:
    """The body of a 503 for a database that cannot answer now (logged without a traceback:
    it is the database's condition, not a bug of ours)."""
    log.warning("storage unavailable: %s", getattr(error, "orig", error))
    return {
        "code": ErrorCode.storage_unavailable,
        "detail": "the database is busy or full: try again shortly",
        "retry_after_s": STORAGE_RETRY_AFTER_S,
    }


async def close_unavailable(websocket: WebSocket, error: Exception) -> None:
    """A WebSocket's 503: the error message, then close code 1013 (not a dropped line)."""
    await websocket.send_json({"type": "error", "status": 503, **storage_unavailable(error)})
    await websocket.close(CloseCode.try_again_later, "storage unavailable: reconnect shortly")


async def _unavailable(request: Request, error: Exception) -> JSONResponse:
    return JSONResponse(
        storage_unavailable(error),
        status_code=status.HTTP_503_SERVICE_UNAVAILABLE,
        headers={"Retry-After": str(STORAGE_RETRY_AFTER_S)},
    )


def install(app: FastAPI) -> None:
    for kind in (*_DOMAIN, StarletteHTTPException):
        app.add_exception_handler(kind, _handle)
    app.add_exception_handler(RequestValidationError, _invalid_request)
    for kind in STORAGE_UNAVAILABLE:
        app.add_exception_handler(kind, _unavailable)

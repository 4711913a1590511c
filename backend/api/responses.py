"""The error answers each route documents in the OpenAPI, and the body they share.

Every error has the same envelope (`ErrorOut`, built by `backend.api.errors`): a stable ``code``,
``detail`` in words (for a 422 of a field, the list of fields and their problems), plus what
the client needs to recover where there is something: the ``kind`` of record not found
(404), the session's ``state``, the ``expected_iteration`` or the ``other_session_id`` (409),
the ``clinics`` to sign in to (409 ``clinic-needed``), ``retry_after_s`` seconds (429, 503).
"""

from typing import Any

from pydantic import BaseModel

from backend.contracts import ErrorCode, SessionState


class FieldError(BaseModel):
    loc: list[str | int]
    msg: str
    type: str


class ClinicChoice(BaseModel):
    """A clinic whose account has the email and password of a sign-in."""

    id: int
    name: str


class ErrorOut(BaseModel):
    code: ErrorCode
    detail: str | list[FieldError]
    kind: str | None = None
    state: SessionState | None = None
    expected_iteration: int | None = None
    other_session_id: int | None = None
    clinics: list[ClinicChoice] | None = None
    retry_after_s: int | None = None


_MEANING = {
    400: "The body could not be read (not JSON, not UTF-8, or not a form)",
    401: "Not signed in, or the token is not (or no longer) valid",
    403: "Signed in, but not allowed to do this",
    404: "No such patient or session (or not in your clinic)",
    409: "The session's state, the iteration order or an archive does not allow this",
    422: "The request is malformed: the fields and their problems",
    429: "Too many failed sign-ins: wait `Retry-After` seconds",
    503: "Storage is busy or full, or sign-ins are queued: retry after `Retry-After` seconds",
}


def errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    return {code: {"model": ErrorOut, "description": _MEANING[code]} for code in codes}


SIGNED_IN = errors(400, 401, 422, 503)
"""Every route a clinician's token opens."""
RECORD = errors(404)
"""Routes that name a patient or session."""
LIFECYCLE = errors(409)
ADMIN = errors(403)
DEVICE_ERRORS = errors(400, 401, 409, 422, 503)
"""The device's REST endpoints (an unknown session is a 401 there: see `routes.device`)."""

"""The values the service and its clients agree on, each spelled once.

Error codes, the session's states, why a session ended or paused, the WebSocket close codes,
the tasks a session's reaches come from, the clinicians' roles, a result's verdict and the
audit log's actions. The
API's schemas type their fields with these enums (so the OpenAPI lists every value), the
routes raise with them, and the dashboard imports them from ``/constants.js``, which
`javascript_module` builds from this module: JavaScript never spells one by hand.

The session's states (and their groups, live and ended), its end and pause reasons, its task
and a clinician's role are columns, so storage defines them (storage imports nothing of the
service); they are named here with the rest. The verdict is the personalizer's
(`personalizer.verdict.VERDICTS`); tests/backend/test_contracts.py holds the two equal.
"""

import enum
import json

from storage.models import (
    ENDED_STATES,
    LIVE_STATES,
    REAL_PATIENT_TASKS,
    EndReason,
    PauseReason,
    Role,
    SessionState,
    TaskKind,
)

__all__ = [
    "ENDED_STATES",
    "LIVE_STATES",
    "REAL_PATIENT_TASKS",
    "AuditAction",
    "CloseCode",
    "EndReason",
    "ErrorCode",
    "PauseReason",
    "Role",
    "SessionState",
    "TaskKind",
    "Verdict",
    "javascript_module",
]


class ErrorCode(enum.StrEnum):
    """The ``code`` of every refusal (``ErrorOut.code``): clients switch on it, never on the
    ``detail``'s wording. docs/api.md says when each is given."""

    # 400, 405: the request itself
    refused = "refused"
    method_not_allowed = "method-not-allowed"
    # 401: who is asking
    not_signed_in = "not-signed-in"
    wrong_credentials = "wrong-credentials"
    wrong_password = "wrong-password"
    sign_in_invalid = "sign-in-invalid"
    sign_in_expired = "sign-in-expired"
    account_deactivated = "account-deactivated"
    signed_out = "signed-out"
    link_invalid = "link-invalid"
    link_expired = "link-expired"
    device_token_missing = "device-token-missing"
    device_token_wrong = "device-token-wrong"
    # 403
    forbidden = "forbidden"
    admin_only = "admin-only"
    # 404
    not_found = "not-found"
    # 409: the records' state
    already_exists = "already-exists"
    patient_has_sessions = "patient-has-sessions"
    wrong_state = "wrong-state"
    iteration_out_of_order = "iteration-out-of-order"
    duplicate_iteration = "duplicate-iteration"
    another_session_live = "another-session-live"
    session_live = "session-live"
    already_decided = "already-decided"
    not_accepted = "not-accepted"
    superseded = "superseded"
    needs_override = "needs-override"
    no_prosthesis = "no-prosthesis"
    wrong_prosthesis = "wrong-prosthesis"
    archived = "archived"
    not_archived = "not-archived"
    own_account = "own-account"
    clinic_needed = "clinic-needed"
    too_many_notes = "too-many-notes"
    practice_session = "practice-session"
    # 422: the values sent
    invalid_input = "invalid-input"
    invalid_settings = "invalid-settings"
    invalid_decision = "invalid-decision"
    invalid_range = "invalid-range"
    invalid_file = "invalid-file"
    # 429, 503: try again later
    too_many_sign_ins = "too-many-sign-ins"
    sign_ins_busy = "sign-ins-busy"
    storage_unavailable = "storage-unavailable"


class CloseCode(enum.IntEnum):
    """Why the server closed a WebSocket (RFC 6455 codes, and 4000 + an HTTP status)."""

    normal = 1000
    try_again_later = 1013
    """Storage cannot answer now: reconnect shortly."""
    fell_behind = 4000
    """A dashboard's stream fell too far behind: reconnect with ``since``."""
    not_signed_in = 4401
    """The token was refused, or was revoked while the socket was open."""
    not_found = 4404
    """No such session (or not in the clinician's clinic)."""

    @classmethod
    def of_status(cls, status_code: int) -> "CloseCode":
        """The close code of a refusal with this HTTP status."""
        return cls(4000 + status_code)


class Verdict(enum.StrEnum):
    """What a session's result says (``ResultOut.verdict``; docs/verdict.md)."""

    converged = "converged"
    not_converged = "not-converged"
    not_found = "not-found"


class AuditAction(enum.StrEnum):
    """What an audit log entry records (``AuditOut.action``, the ``action`` filter of
    ``GET /api/audit``); the dashboard words each (views/audit.js)."""

    # signing in and out, the clinic and its clinicians
    sign_in = "sign-in"
    sign_out = "sign-out"
    create_clinic = "create-clinic"
    create_clinician = "create-clinician"
    update_clinician = "update-clinician"
    reset_password = "reset-password"
    # patients
    create_patient = "create-patient"
    update_patient = "update-patient"
    archive_patient = "archive-patient"
    restore_patient = "restore-patient"
    # a session's life
    create_session = "create-session"
    import_session = "import-session"
    device_token = "device-token"
    start = "start"
    pause = "pause"
    resume = "resume"
    hold = "hold"
    release = "release"
    stop = "stop"
    finish = "finish"
    note = "note"
    archive_session = "archive-session"
    restore_session = "restore-session"
    # its result, signed, and the prosthesis
    accept = "accept"
    reject = "reject"
    revoke = "revoke"
    configure = "configure"
    configured = "configured"
    # what left the service
    export = "export"


_ENUMS: tuple[type[enum.Enum], ...] = (
    ErrorCode,
    SessionState,
    EndReason,
    PauseReason,
    CloseCode,
    TaskKind,
    Role,
    Verdict,
    AuditAction,
)


def javascript_module() -> str:
    """The ES module ``/constants.js``: each enum as a frozen object of name → value, and the
    groups (live and ended states, the tasks a real patient did) as frozen arrays."""
    lines = ["// Built by the server from backend/contracts.py: the values it sends and expects."]
    for kind in _ENUMS:
        members = {member.name: member.value for member in kind}
        lines.append(f"export const {kind.__name__} = Object.freeze({json.dumps(members)});")
    groups = (
        ("LIVE_STATES", LIVE_STATES),
        ("ENDED_STATES", ENDED_STATES),
        ("REAL_PATIENT_TASKS", REAL_PATIENT_TASKS),
    )
    for name, members in groups:
        values = sorted(members) if isinstance(members, frozenset) else list(members)
        lines.append(f"export const {name} = Object.freeze({json.dumps(values)});")
    return "\n".join(lines) + "\n"

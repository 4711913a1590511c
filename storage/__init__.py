"""SynergyFit storage: SQLAlchemy models, engine set-up, migrations and plain query functions.

Every function takes a SQLAlchemy `Session` and adds or flushes; the use case that calls it
commits once. The exception is `record_iteration`, which is a whole use case by itself: it
commits, because that commit is what acknowledges a reach. Refusals are the exceptions in
`storage.errors`. Nothing here imports the personalizer or the web layer: personalizer and
task states are JSON that storage keeps without reading.
"""

from storage.audit import audit, audit_log
from storage.clinicians import (
    authenticate,
    count_clinicians,
    create_clinician,
    get_clinician,
    get_clinician_by_email,
    list_clinicians,
    set_password,
)
from storage.db import DEFAULT_DATABASE_URL, make_engine, make_sessionmaker
from storage.errors import (
    AlreadyDecided,
    AlreadyExists,
    AnotherSessionLive,
    DuplicateIteration,
    IterationOutOfOrder,
    NotFound,
    PatientHasSessions,
    StorageError,
    WrongState,
)
from storage.iterations import get_iteration, list_iterations, record_iteration
from storage.migrate import upgrade
from storage.models import (
    AuditEntry,
    Clinician,
    EndReason,
    FittingSession,
    Iteration,
    Patient,
    PersonalizedSynergy,
    Role,
    SessionNote,
    SessionState,
    Side,
    TaskKind,
)
from storage.patients import (
    create_patient,
    delete_patient,
    get_patient,
    get_patient_by_code,
    list_patients,
)
from storage.results import (
    accept_result,
    accepted_synergy,
    accepted_theta_of,
    add_note,
    list_notes,
    personalized_synergies,
    reject_result,
)
from storage.sessions import (
    create_session,
    device_token_matches,
    fail_session,
    finish_session,
    get_session,
    hold_theta,
    issue_device_token,
    list_sessions,
    live_session_of,
    pause_session,
    resume_session,
    start_session,
    stop_session,
)

__all__ = [
    "DEFAULT_DATABASE_URL",
    "AlreadyDecided",
    "AlreadyExists",
    "AnotherSessionLive",
    "AuditEntry",
    "Clinician",
    "DuplicateIteration",
    "EndReason",
    "FittingSession",
    "Iteration",
    "IterationOutOfOrder",
    "NotFound",
    "Patient",
    "PatientHasSessions",
    "PersonalizedSynergy",
    "Role",
    "SessionNote",
    "SessionState",
    "Side",
    "StorageError",
    "TaskKind",
    "WrongState",
    "accept_result",
    "accepted_synergy",
    "accepted_theta_of",
    "add_note",
    "audit",
    "audit_log",
    "authenticate",
    "count_clinicians",
    "create_clinician",
    "create_patient",
    "create_session",
    "delete_patient",
    "device_token_matches",
    "fail_session",
    "finish_session",
    "get_clinician",
    "get_clinician_by_email",
    "get_iteration",
    "get_patient",
    "get_patient_by_code",
    "get_session",
    "hold_theta",
    "issue_device_token",
    "list_clinicians",
    "list_iterations",
    "list_notes",
    "list_patients",
    "list_sessions",
    "live_session_of",
    "make_engine",
    "make_sessionmaker",
    "pause_session",
    "personalized_synergies",
    "record_iteration",
    "reject_result",
    "resume_session",
    "set_password",
    "start_session",
    "stop_session",
    "upgrade",
]

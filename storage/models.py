"""The tables: clinics, clinicians, patients, fitting sessions, iterations, session notes,
personalized synergies, signatures, audit.

Conventions:
- Every timestamp is an aware UTC `datetime` (`UTCDateTime`), set by Python, not the server,
  so SQLite and PostgreSQL rows are identical.
- Enumerations are stored as short strings with a CHECK constraint (not PostgreSQL enum
  types), so adding a value later is a plain batch migration on both backends.
- JSON columns hold what only the personalizer or the task understands (settings, state);
  storage never looks inside them. A reach's trajectory is stored packed
  (`storage.trajectories`, a few kilobytes instead of a hundred of JSON text).
- Floats are `Float` (8-byte IEEE on both backends), so a stored θ reads back bit-identical.
"""

import enum
from datetime import datetime
from typing import Any, ClassVar

from sqlalchemy import (
    JSON,
    CheckConstraint,
    Enum,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    String,
    Text,
    UniqueConstraint,
    text,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

from storage.types import PackedTrajectory, UTCDateTime, utcnow

# Deterministic constraint names, so migrations can name what they drop (SQLite batch mode
# needs names to find constraints again).
NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}

Json = dict[str, Any]


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING_CONVENTION)
    type_annotation_map: ClassVar[dict[Any, Any]] = {datetime: UTCDateTime(), Json: JSON()}


def _enum(cls: type[enum.Enum], name: str, length: int = 16) -> Enum:
    return Enum(
        cls,
        name=name,
        native_enum=False,
        create_constraint=True,
        length=length,
        values_callable=lambda members: [m.value for m in members],
    )


class Role(enum.StrEnum):
    clinician = "clinician"
    admin = "admin"


class Side(enum.StrEnum):
    left = "left"
    right = "right"


class AmputationLevel(enum.StrEnum):
    """Where the arm was amputated: the levels a prosthetic elbow is fitted at."""

    transhumeral = "transhumeral"
    elbow_disarticulation = "elbow-disarticulation"
    shoulder_disarticulation = "shoulder-disarticulation"


class TaskKind(enum.StrEnum):
    simulated = "simulated"  # grey-box simulated subject
    kinematic = "kinematic"  # simulated two-link arm
    connected = "connected"  # a VR application or device over the task endpoints
    imported = "imported"  # recorded by another system, read from a file; read-only


REAL_PATIENT_TASKS = frozenset({TaskKind.connected, TaskKind.imported})
"""The tasks a real patient did: only their sessions enter the clinical record (FHIR, the
clinical part of a patient's report); simulated ones are practice."""


class EndReason(enum.StrEnum):
    """Why a session ended."""

    planned = "planned"  # every planned scored reach was made
    confident = "confident"  # stopped early: the verdict was converged and stayed so
    stopped = "stopped"  # a clinician stopped it
    too_many_failed_reaches = "too-many-failed-reaches"


class Signed(enum.StrEnum):
    """What a clinician's signature decided about a session's result."""

    accept = "accept"
    reject = "reject"
    revoke = "revoke"


class PauseReason(enum.StrEnum):
    """Why the service paused a session (a clinician's pause has no reason)."""

    failed_reaches = "failed-reaches"  # failed reaches in a row: check the task and the patient
    storage_unavailable = "storage-unavailable"  # the database could not take reaches for a while


class SessionState(enum.StrEnum):
    created = "created"
    running = "running"
    paused = "paused"
    finished = "finished"
    stopped = "stopped"
    failed = "failed"


LIVE_STATES = (SessionState.running, SessionState.paused)
"""A live session takes reaches (or will, once resumed); a patient has at most one."""
OPEN_STATES = (SessionState.created, *LIVE_STATES)
ENDED_STATES = (SessionState.finished, SessionState.stopped, SessionState.failed)
"""A session that will take no more reaches."""


class Clinic(Base):
    """A clinic: its clinicians see its patients (and their sessions) and no one else's."""

    __tablename__ = "clinics"

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Clinician(Base):
    """A clinician's account in one clinic. The email is unique within the clinic: a person
    working in two clinics has an account in each (`storage.clinicians`)."""

    __tablename__ = "clinicians"
    __table_args__ = (UniqueConstraint("clinic_id", "email"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    clinic_id: Mapped[int] = mapped_column(ForeignKey("clinics.id"), index=True)
    email: Mapped[str] = mapped_column(String(254))  # stored lower-case
    display_name: Mapped[str] = mapped_column(String(200))
    password_hash: Mapped[str] = mapped_column(String(200))  # argon2id, encoded with its params
    role: Mapped[Role] = mapped_column(_enum(Role, "role"), default=Role.clinician)
    active: Mapped[bool] = mapped_column(default=True)  # clinicians are deactivated, never deleted
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    sign_in_generation: Mapped[int] = mapped_column(default=0, server_default="0")
    """Carried by each token issued; raised to end every sign-in at once (a password reset,
    a deactivation or reactivation)."""


class SignOut(Base):
    """A token signed out before its expiry, kept until then (a later check refuses it)."""

    __tablename__ = "sign_outs"

    token_id: Mapped[str] = mapped_column(String(64), primary_key=True)
    expires_at: Mapped[datetime] = mapped_column(index=True)


class SignInCount(Base):
    """Sign-in attempts of one key (an email and client address, a client address, an email
    and known device) in its current window; shared by every server process. The key is
    stored as its SHA-256 digest: no email or address is kept here."""

    __tablename__ = "sign_in_counts"

    key: Mapped[str] = mapped_column(String(64), primary_key=True)
    window_started_s: Mapped[float] = mapped_column(index=True)
    """Seconds since the epoch (compared and reset in SQL, in one statement)."""
    attempts: Mapped[int]


class KnownDevice(Base):
    """A browser that signed a clinician in before (its cookie's SHA-256 digest): its correct
    password goes through while strangers' attempts on the same account are throttled."""

    __tablename__ = "known_devices"

    device: Mapped[str] = mapped_column(String(64), primary_key=True)
    clinician_id: Mapped[int] = mapped_column(ForeignKey("clinicians.id"), index=True)
    signed_in_at: Mapped[datetime] = mapped_column(default=utcnow, index=True)


class Patient(Base):
    """A pseudonymous patient: the code is the only identifier the dashboard needs, unique
    within the patient's clinic (the clinic of the clinician who registered them)."""

    __tablename__ = "patients"
    __table_args__ = (UniqueConstraint("clinic_id", "code"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    clinic_id: Mapped[int] = mapped_column(ForeignKey("clinics.id"), index=True)
    code: Mapped[str] = mapped_column(String(64))
    display_name: Mapped[str | None] = mapped_column(String(200))
    side: Mapped[Side | None] = mapped_column(_enum(Side, "side"))  # the amputated side
    amputation_level: Mapped[AmputationLevel | None] = mapped_column(
        _enum(AmputationLevel, "amputation_level", 32)
    )
    residual_limb_cm: Mapped[float | None]  # measured, acromion to the residual limb's end
    upper_arm_cm: Mapped[float | None]  # the kinematic model's shoulder-to-elbow segment
    forearm_cm: Mapped[float | None]  # the kinematic model's forearm + hand (the prosthesis)
    prosthesis_model: Mapped[str | None] = mapped_column(String(100))
    prosthesis_serial: Mapped[str | None] = mapped_column(String(64))
    notes: Mapped[str | None] = mapped_column(Text)
    created_by_id: Mapped[int] = mapped_column(ForeignKey("clinicians.id"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    archived_at: Mapped[datetime | None]  # out of the usual lists, every record kept


class FittingSession(Base):
    """One fitting session; its row also holds the state after the last recorded iteration.

    Its `result` (θ, sd, 95 % interval, verdict and reason, `personalizer.verdict.Result`, with
    the counts it rests on) is written when it ends; it becomes the patient's personalized
    synergy only when a clinician accepts it (`accepted` true, a `PersonalizedSynergy` row).

    `next_iteration`, `theta`, `theta_hat`, `personalizer_state` and `task_state` are rewritten
    in the same transaction as each iteration row (`storage.record_iteration`), so resuming a
    session reads this one row: no replay, and nothing to derive from the iteration history.
    At creation they hold the initial personalizer and task state. The personalizer's tuning and
    settings are the columns `tuning` and `personalizer_settings` only: the state
    holds what changes from reach to reach, nothing else. The session's safe range and step
    are the columns `theta_min`, `theta_max` and `max_step` only: the stored settings leave
    them out (`personalizer.base.RANGE_FIELDS`).

    A simulated session is driven by one server process at a time: `driver` names it, and its
    lease runs until `lease_expires_at` (renewed while it lives; another process takes an
    expired one over).
    """

    __tablename__ = "fitting_sessions"
    __table_args__ = (
        CheckConstraint("planned_iterations >= 1", name="planned_iterations_positive"),
        CheckConstraint("next_iteration >= 1", name="next_iteration_positive"),
        # One running (or paused) session per patient, kept by the database itself, so two
        # starts racing on two processes cannot both win.
        Index(
            "uq_fitting_sessions_one_live_per_patient",
            "patient_id",
            unique=True,
            sqlite_where=text("state IN ('running', 'paused')"),
            postgresql_where=text("state IN ('running', 'paused')"),
        ),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    patient_id: Mapped[int] = mapped_column(ForeignKey("patients.id"), index=True)
    clinician_id: Mapped[int] = mapped_column(ForeignKey("clinicians.id"))
    task_kind: Mapped[TaskKind] = mapped_column(_enum(TaskKind, "task_kind"))
    tuning: Mapped[str] = mapped_column("personalizer_kind", String(32))
    """The name of the tuning (`personalizer.TUNINGS`): its algorithm and its settings' base.
    The column keeps the name it was first given."""
    personalizer_settings: Mapped[Json]  # the full settings, defaults included
    seed: Mapped[int | None]  # simulated tasks
    subject: Mapped[Json | None]  # simulated-subject parameters (named subjects expanded)
    speed: Mapped[float | None]  # simulated iterations per second; None = real time
    start_theta: Mapped[float]
    theta_min: Mapped[float]  # the session's safe range: every θ it applies lies in it
    theta_max: Mapped[float]
    max_step: Mapped[float]  # the largest change of θ between two reaches
    planned_iterations: Mapped[int]
    state: Mapped[SessionState] = mapped_column(
        _enum(SessionState, "state"), default=SessionState.created
    )
    failure: Mapped[str | None] = mapped_column(Text)  # why, when state is failed
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    started_at: Mapped[datetime | None]
    ended_at: Mapped[datetime | None]
    next_iteration: Mapped[int] = mapped_column(default=1)
    theta: Mapped[float]  # to apply on reach `next_iteration`
    theta_hat: Mapped[float]
    personalizer_state: Mapped[Json]  # what changes per reach; kind and settings are columns
    task_state: Mapped[Json | None]  # simulated tasks; a connected device keeps its own
    stop_when_confident: Mapped[bool] = mapped_column(default=False)
    prior_session_id: Mapped[int | None] = mapped_column(ForeignKey("fitting_sessions.id"))
    """The session whose accepted θ this one started from and took as its prior."""
    held_theta: Mapped[float | None]  # a clinician holds θ here; None while adapting
    pause_reason: Mapped[str | None] = mapped_column(Text)  # a PauseReason: the service paused it
    result: Mapped[Json | None]  # when finished or stopped
    end_reason: Mapped[EndReason | None] = mapped_column(_enum(EndReason, "end_reason", 32))
    accepted: Mapped[bool | None]  # a clinician's decision on the result; None: undecided
    decided_by_id: Mapped[int | None] = mapped_column(ForeignKey("clinicians.id"))
    decided_at: Mapped[datetime | None]
    device_token_hash: Mapped[str | None] = mapped_column(String(64))  # sha256 hex
    driver: Mapped[str | None] = mapped_column(String(64))  # the process driving a simulation
    lease_expires_at: Mapped[datetime | None]
    archived_at: Mapped[datetime | None]  # out of the usual lists; never while running or paused


class Iteration(Base):
    """One reach: what it measured and what changed at it. `index` counts every reach from 1,
    discarded ones included (they cost the patient time too); the personalizer's own step
    counter lives in its state, which only the session row holds (the state after the latest
    reach: a copy per row would grow the storage with the square of the session's length).

    A discarded reach (over 3 s) is stored with `discarded` true, no estimates, and the
    personalizer state unchanged: θ does not move and the same θ is applied again.
    """

    __tablename__ = "iterations"
    __table_args__ = (
        UniqueConstraint("session_id", "index"),
        CheckConstraint('"index" >= 1', name="index_positive"),
        CheckConstraint("discarded OR score IS NOT NULL", name="score_unless_discarded"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    session_id: Mapped[int] = mapped_column(ForeignKey("fitting_sessions.id"))
    index: Mapped[int] = mapped_column(Integer)
    theta: Mapped[float]  # applied on this reach
    theta_hat: Mapped[float]  # estimate after the update
    score: Mapped[float | None]
    end_error_cm: Mapped[float | None]
    reach_time_s: Mapped[float | None]
    discarded: Mapped[bool] = mapped_column(default=False)
    filtered_score: Mapped[float | None]
    gradient: Mapped[float | None]
    curvature: Mapped[float | None]
    uncertainty: Mapped[float | None]  # sd of θ̂ (θ units), where the personalizer reports one
    mode: Mapped[str | None] = mapped_column(String(16))  # optimizer mode after the update
    held: Mapped[bool] = mapped_column(default=False)  # θ was held by a clinician
    # The arm over the reach (storage.trajectories), read only when asked for
    trajectory: Mapped[Json | None] = mapped_column(PackedTrajectory, deferred=True)
    lsl_clock: Mapped[Json | None]  # the reach on LSL's clocks (synergyfit lsl-bridge)
    received_at: Mapped[datetime] = mapped_column(default=utcnow)


class SessionNote(Base):
    """A clinician's timestamped note on a session."""

    __tablename__ = "session_notes"

    id: Mapped[int] = mapped_column(primary_key=True)
    session_id: Mapped[int] = mapped_column(ForeignKey("fitting_sessions.id"), index=True)
    clinician_id: Mapped[int] = mapped_column(ForeignKey("clinicians.id"))
    text: Mapped[str] = mapped_column(Text)
    at: Mapped[datetime] = mapped_column(default=utcnow)
    reach: Mapped[int | None]  # the last reach recorded when it was written; None: before any


class PersonalizedSynergy(Base):
    """A θ a clinician accepted for the patient from a finished session's result.

    The newest one not revoked is the patient's personalized synergy; the rows are its
    history. `theta` is the accepted value (the result's, or one the clinician chose inside the
    range the session applied); the evidence is the session's `result`. `accepted_by_id` is
    None only for synergies recorded before results needed a clinician's acceptance (migration
    0003). A revoked one (`revoked_at`) stays in the history and is nobody's θ; the signed
    revocation is a `Signature` of its session.
    """

    __tablename__ = "personalized_synergies"

    id: Mapped[int] = mapped_column(primary_key=True)
    patient_id: Mapped[int] = mapped_column(ForeignKey("patients.id"), index=True)
    session_id: Mapped[int] = mapped_column(ForeignKey("fitting_sessions.id"), unique=True)
    theta: Mapped[float]
    accepted_by_id: Mapped[int | None] = mapped_column(ForeignKey("clinicians.id"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    revoked_at: Mapped[datetime | None]


class Signature(Base):
    """A clinician's signed decision on a session's result: who, when, what it means, why.

    The clinician confirmed it with their password. `meaning` is the sentence they signed
    ("accepted as the patient's personalized θ"), kept as it was shown; `reason` is theirs (a
    rejection's, a revocation's, or an override's when the verdict was not converged:
    `override` true). `theta` is the θ accepted or revoked.
    """

    __tablename__ = "signatures"

    id: Mapped[int] = mapped_column(primary_key=True)
    session_id: Mapped[int] = mapped_column(ForeignKey("fitting_sessions.id"), index=True)
    clinician_id: Mapped[int] = mapped_column(ForeignKey("clinicians.id"))
    action: Mapped[Signed] = mapped_column(_enum(Signed, "signed_action"))
    meaning: Mapped[str] = mapped_column(Text)
    reason: Mapped[str | None] = mapped_column(Text)
    override: Mapped[bool] = mapped_column(default=False)
    theta: Mapped[float | None]
    at: Mapped[datetime] = mapped_column(default=utcnow)


class ProsthesisConfiguration(Base):
    """An accepted θ sent to the patient's prosthesis (by its serial), and when the device
    acknowledged it: from then on, that θ is on that prosthesis.

    `signature_id` is the acceptance the θ comes from (the decision it carries out). A
    configuration not yet acknowledged (`acknowledged_at` null) is waiting for the device; a
    newer one for the same prosthesis replaces it.
    """

    __tablename__ = "prosthesis_configurations"

    id: Mapped[int] = mapped_column(primary_key=True)
    patient_id: Mapped[int] = mapped_column(ForeignKey("patients.id"), index=True)
    session_id: Mapped[int] = mapped_column(ForeignKey("fitting_sessions.id"))
    signature_id: Mapped[int] = mapped_column(ForeignKey("signatures.id"))
    serial: Mapped[str] = mapped_column(String(64))
    theta: Mapped[float]
    requested_by_id: Mapped[int] = mapped_column(ForeignKey("clinicians.id"))
    requested_at: Mapped[datetime] = mapped_column(default=utcnow)
    acknowledged_at: Mapped[datetime | None]


class AuditEntry(Base):
    """Who did what to which patient or session, and when.

    `patient_id` and `session_id` are plain integers, not foreign keys: the log must outlive
    the rows it talks about (a deleted patient's "delete" entry, for one).
    """

    __tablename__ = "audit_log"

    id: Mapped[int] = mapped_column(primary_key=True)
    at: Mapped[datetime] = mapped_column(default=utcnow, index=True)
    clinician_id: Mapped[int | None] = mapped_column(ForeignKey("clinicians.id"))  # None: system
    action: Mapped[str] = mapped_column(String(32))
    patient_id: Mapped[int | None] = mapped_column(index=True)
    session_id: Mapped[int | None] = mapped_column(index=True)
    detail: Mapped[Json | None]

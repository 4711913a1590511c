"""What a report shows, gathered from storage once: rows and derived numbers, no layout.

A report states the session as stored: its result (θ, interval, verdict) as the session ended
with it, or, while it is open, computed by the same function (`results.session_result`) from
the reaches so far; the clinician's decision on it; and the θ accepted from it, if any.
"""

import dataclasses
from collections.abc import Sequence
from datetime import UTC, datetime, timedelta, tzinfo
from functools import cached_property
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

import storage
from backend.live import results
from personalizer import preference_map, task
from storage import (
    Clinician,
    FittingSession,
    Iteration,
    Patient,
    PersonalizedSynergy,
    ProsthesisConfiguration,
    SessionNote,
    Signature,
)
from storage.types import utcnow

MOVING_AVERAGE_REACHES = 10
"""Window of the score's moving average, in scored reaches (the 'first/last 10' of the result)."""


@dataclasses.dataclass(frozen=True)
class Provenance:
    """Who the report is for and who made it, when."""

    clinic: str
    generated_by: str
    generated_at: datetime = dataclasses.field(default_factory=utcnow)
    zone: tzinfo = UTC
    """The clinic's time zone: every time in the report is in it, its name beside it."""

    def at(self, moment: datetime | None, seconds: bool = True) -> str:
        if moment is None:
            return "—"
        local = moment.astimezone(self.zone)
        return f"{local:%Y-%m-%d %H:%M{':%S' if seconds else ''}} {local:%Z}"


@dataclasses.dataclass(frozen=True)
class SessionReport:
    provenance: Provenance
    session: FittingSession
    patient: Patient
    clinician: Clinician
    iterations: Sequence[Iteration]
    """Every reach, discarded ones included, in order."""
    result: dict[str, Any]
    """The session's result (`results.session_result`): stored when it ended, else so far."""
    synergy: PersonalizedSynergy | None
    """The θ accepted from this session, if it was and the acceptance was not revoked."""
    superseded_by: int | None
    """The later session whose acceptance replaced this one's θ as the patient's."""
    decided_by: Clinician | None
    """Who accepted or rejected the result."""
    signatures: Sequence[tuple[Signature, str]]
    """The signed decisions on the result, oldest first, each with its signer's name."""
    notes: Sequence[tuple[SessionNote, str]]
    """The clinicians' notes, oldest first, each with its author's name."""

    @cached_property
    def scored(self) -> list[Iteration]:
        return [r for r in self.iterations if not r.discarded]

    @cached_property
    def discarded(self) -> list[Iteration]:
        return [r for r in self.iterations if r.discarded]

    @cached_property
    def held_stretches(self) -> list[tuple[int, int]]:
        """(first, last) reach index of each run of reaches made at a held θ."""
        runs: list[tuple[int, int]] = []
        for row in self.iterations:
            if not row.held:
                continue
            if runs and runs[-1][1] == row.index - 1:
                runs[-1] = (runs[-1][0], row.index)
            else:
                runs.append((row.index, row.index))
        return runs

    @cached_property
    def mean_scores(self) -> tuple[float | None, float | None]:
        """Mean score of the first and of the last `MOVING_AVERAGE_REACHES` scored reaches."""
        scores = [r.score for r in self.scored]
        if not scores:
            return None, None
        k = MOVING_AVERAGE_REACHES
        return float(np.mean(scores[:k])), float(np.mean(scores[-k:]))

    @property
    def bounds(self) -> tuple[float, float]:
        """The session's safe θ range."""
        return self.session.theta_min, self.session.theta_max

    @cached_property
    def preference_map(self) -> preference_map.PreferenceMap | None:
        return preference_map.fit([r.theta for r in self.scored], [r.score for r in self.scored])

    @property
    def duration(self) -> timedelta | None:
        """From the start to the end, or to the last reach while the session is open."""
        start = self.session.started_at
        end = self.session.ended_at or (
            self.iterations[-1].received_at if self.iterations else None
        )
        return end - start if start and end else None

    def score_moving_average(self) -> np.ndarray:
        """Trailing mean of the scored reaches' scores, over up to `MOVING_AVERAGE_REACHES`."""
        scores = np.array([r.score for r in self.scored], dtype=float)
        sums = np.cumsum(np.insert(scores, 0, 0.0))
        k = np.arange(1, len(scores) + 1)
        width = np.minimum(k, MOVING_AVERAGE_REACHES)
        return (sums[k] - sums[k - width]) / width


@dataclasses.dataclass(frozen=True)
class PatientReport:
    provenance: Provenance
    patient: Patient
    sessions: Sequence[FittingSession]
    """The sessions with a real patient (connected, imported), newest first, as everywhere."""
    practice: Sequence[FittingSession]
    """Simulated sessions, newest first: practice, kept apart from the clinical record."""
    synergies: Sequence[PersonalizedSynergy]
    """Oldest first: the accepted θ over time, revoked ones (`revoked_at`) included."""
    personalized: PersonalizedSynergy | None
    """The patient's personalized θ now: the newest accepted and not revoked."""
    prosthesis: Sequence[ProsthesisConfiguration]
    """Which θ was on which prosthesis since when, oldest first (acknowledged by the device)."""
    clinicians: dict[int, Clinician]
    """Who ran each session or decided on its result, by id."""
    latest: SessionReport | None
    """The newest session that has started (else the newest), None without any session."""

    @property
    def bounds(self) -> tuple[float, float]:
        """The safe θ range of every session: the default, widened to each session's own."""
        low = min((s.theta_min for s in self.sessions), default=task.THETA_MIN)
        high = max((s.theta_max for s in self.sessions), default=task.THETA_MAX)
        return min(low, task.THETA_MIN), max(high, task.THETA_MAX)


def session_report(
    db: Session, session_id: int, provenance: Provenance, *, iterations: bool = True
) -> SessionReport:
    """Raises `storage.NotFound` for an unknown session. `iterations` False: without them
    (for a reader that takes them a page at a time, `storage.iteration_pages`)."""
    session = storage.get_session(db, session_id)
    synergies = storage.personalized_synergies(db, session.patient_id)
    notes = storage.list_notes(db, session.id)
    signatures = storage.signatures_of(db, session.id)
    authors = {
        c: storage.get_clinician(db, c).display_name
        for c in {n.clinician_id for n in notes} | {s.clinician_id for s in signatures}
    }
    return SessionReport(
        provenance=provenance,
        session=session,
        patient=storage.get_patient(db, session.patient_id),
        clinician=storage.get_clinician(db, session.clinician_id),
        iterations=storage.list_iterations(db, session.id) if iterations else (),
        result=session.result or results.session_result(db, session),
        synergy=next(
            (s for s in synergies if s.session_id == session.id and s.revoked_at is None), None
        ),
        superseded_by=storage.superseded_by(db, session),
        decided_by=session.decided_by_id and storage.get_clinician(db, session.decided_by_id),
        notes=[(n, authors[n.clinician_id]) for n in notes],
        signatures=[(s, authors[s.clinician_id]) for s in signatures],
    )


def patient_report(db: Session, patient: Patient, provenance: Provenance) -> PatientReport:
    everything = storage.list_sessions(db, patient_id=patient.id)
    sessions = [s for s in everything if s.task_kind in storage.REAL_PATIENT_TASKS]
    clinicians = {s.clinician_id for s in everything} | {
        s.decided_by_id for s in everything if s.decided_by_id
    }
    started = [s for s in sessions if s.started_at is not None]
    latest = (started or sessions)[0] if sessions else None
    return PatientReport(
        provenance=provenance,
        patient=patient,
        sessions=sessions,
        practice=[s for s in everything if s.task_kind not in storage.REAL_PATIENT_TASKS],
        synergies=storage.personalized_synergies(db, patient.id),
        personalized=storage.accepted_synergy(db, patient.id),
        prosthesis=storage.prosthesis_history(db, patient.id),
        clinicians={c: storage.get_clinician(db, c) for c in clinicians},
        latest=session_report(db, latest.id, provenance) if latest else None,
    )

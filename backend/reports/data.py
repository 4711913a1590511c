"""What a report shows, gathered from storage once: rows and derived numbers, no layout.

A report states the session as stored: the personalized θ and its convergence come from the
finish (`PersonalizedSynergy`), and the evidence a finished session stored is recomputed by
the same function (`fitting.evidence`) for a session that did not finish.
"""

import dataclasses
from collections.abc import Sequence
from datetime import datetime, timedelta
from functools import cached_property
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

import storage
from backend import fitting
from personalizer import preference_map
from storage import Clinician, FittingSession, Iteration, Patient, PersonalizedSynergy
from storage.types import utcnow

MOVING_AVERAGE_REACHES = 10
"""Window of the score's moving average, in scored reaches (the 'first/last 10' of the result)."""


@dataclasses.dataclass(frozen=True)
class Provenance:
    """Who the report is for and who made it, when."""

    clinic: str
    generated_by: str
    generated_at: datetime = dataclasses.field(default_factory=utcnow)


@dataclasses.dataclass(frozen=True)
class SessionReport:
    provenance: Provenance
    session: FittingSession
    patient: Patient
    clinician: Clinician
    iterations: Sequence[Iteration]
    """Every reach, discarded ones included, in order."""
    synergy: PersonalizedSynergy | None
    """Set when the session finished."""

    @cached_property
    def scored(self) -> list[Iteration]:
        return [r for r in self.iterations if not r.discarded]

    @cached_property
    def discarded(self) -> list[Iteration]:
        return [r for r in self.iterations if r.discarded]

    @cached_property
    def evidence(self) -> dict[str, Any]:
        return (
            self.synergy.evidence if self.synergy else fitting.evidence(self.session, self.scored)
        )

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
    """Oldest first."""
    synergies: Sequence[PersonalizedSynergy]
    """Oldest first: the personalized θ over time."""
    clinicians: dict[int, Clinician]
    """Who ran each session, by id."""
    latest: SessionReport | None
    """The newest session that has started (else the newest), None without any session."""


def session_report(db: Session, session_id: int, provenance: Provenance) -> SessionReport:
    """Raises `storage.NotFound` for an unknown session."""
    session = storage.get_session(db, session_id)
    synergies = storage.personalized_synergies(db, session.patient_id)
    return SessionReport(
        provenance=provenance,
        session=session,
        patient=storage.get_patient(db, session.patient_id),
        clinician=storage.get_clinician(db, session.clinician_id),
        iterations=storage.list_iterations(db, session.id),
        synergy=next((s for s in synergies if s.session_id == session.id), None),
    )


def patient_report(db: Session, patient: Patient, provenance: Provenance) -> PatientReport:
    sessions = list(reversed(storage.list_sessions(db, patient_id=patient.id)))
    clinicians = {s.clinician_id for s in sessions}
    started = [s for s in sessions if s.started_at is not None]
    latest = (started or sessions)[-1] if sessions else None
    return PatientReport(
        provenance=provenance,
        patient=patient,
        sessions=sessions,
        synergies=storage.personalized_synergies(db, patient.id),
        clinicians={c: storage.get_clinician(db, c) for c in clinicians},
        latest=session_report(db, latest.id, provenance) if latest else None,
    )

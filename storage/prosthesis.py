"""The θ on the patient's prosthesis: an accepted θ sent to it, acknowledged by the device.

A configuration is requested by a clinician (`request_configuration`) and waits for the
device of the session it came from (`pending_configuration`); the device's acknowledgement is
one conditional UPDATE (`... WHERE acknowledged_at IS NULL`), so it counts once, and it
names the prosthesis's serial, which must be the one the configuration was sent to. The
acknowledged ones, oldest first, are the prosthesis's history. Add and flush, never commit.
"""

from collections.abc import Sequence

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from storage.errors import NotFound, WrongProsthesis
from storage.models import ProsthesisConfiguration
from storage.types import utcnow


def request_configuration(
    db: Session,
    *,
    patient_id: int,
    session_id: int,
    signature_id: int,
    serial: str,
    theta: float,
    clinician_id: int,
) -> ProsthesisConfiguration:
    configuration = ProsthesisConfiguration(
        patient_id=patient_id,
        session_id=session_id,
        signature_id=signature_id,
        serial=serial,
        theta=theta,
        requested_by_id=clinician_id,
    )
    db.add(configuration)
    db.flush()
    return configuration


def pending_configuration(db: Session, session_id: int) -> ProsthesisConfiguration | None:
    """The newest configuration from this session the device has not acknowledged yet."""
    return db.scalars(
        select(ProsthesisConfiguration)
        .where(
            ProsthesisConfiguration.session_id == session_id,
            ProsthesisConfiguration.acknowledged_at.is_(None),
        )
        .order_by(ProsthesisConfiguration.id.desc())
    ).first()


def acknowledge_configuration(
    db: Session, configuration_id: int, session_id: int, serial: str
) -> ProsthesisConfiguration:
    """The device holds the configuration's θ from now on; a second acknowledgement changes
    nothing. `WrongProsthesis` when the serial is not the one it was sent to."""
    configuration = db.get(ProsthesisConfiguration, configuration_id)
    if configuration is None or configuration.session_id != session_id:
        raise NotFound("configuration", configuration_id)
    if configuration.serial != serial:
        raise WrongProsthesis(configuration.serial, serial)
    db.execute(
        update(ProsthesisConfiguration)
        .where(
            ProsthesisConfiguration.id == configuration_id,
            ProsthesisConfiguration.acknowledged_at.is_(None),
        )
        .values(acknowledged_at=utcnow())
    )
    db.refresh(configuration)
    return configuration


def prosthesis_history(db: Session, patient_id: int) -> Sequence[ProsthesisConfiguration]:
    """Which θ was on which prosthesis since when: the acknowledged configurations, oldest
    first."""
    return db.scalars(
        select(ProsthesisConfiguration)
        .where(
            ProsthesisConfiguration.patient_id == patient_id,
            ProsthesisConfiguration.acknowledged_at.is_not(None),
        )
        .order_by(ProsthesisConfiguration.acknowledged_at, ProsthesisConfiguration.id)
    ).all()

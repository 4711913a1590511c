"""Ending sign-ins before their tokens expire: one token (signing out), or all of a clinician's.

Kept in the database, so every server process refuses the same tokens.
"""

from datetime import datetime

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from storage.models import Clinician, SignOut
from storage.types import utcnow


def sign_out(db: Session, token_id: str, expires_at: datetime) -> None:
    """Refuse the token `token_id` from now on (the ones already expired are forgotten)."""
    db.execute(delete(SignOut).where(SignOut.expires_at < utcnow()))
    if db.get(SignOut, token_id) is None:
        db.add(SignOut(token_id=token_id, expires_at=expires_at))
    db.flush()


def signed_out(db: Session, token_id: str) -> bool:
    return db.scalar(select(SignOut.token_id).where(SignOut.token_id == token_id)) is not None


def end_sign_ins(db: Session, clinician: Clinician) -> None:
    """Refuse every token issued to `clinician` until now."""
    clinician.sign_in_generation += 1
    db.flush()


def sign_in_ended(db: Session, clinician: Clinician, generation: int, token_id: str) -> bool:
    """Whether the sign-in `token_id` (of sign-in generation `generation`) no longer stands:
    its clinician deactivated, their sign-ins ended since, or this one signed out."""
    return (
        not clinician.active
        or generation != clinician.sign_in_generation
        or signed_out(db, token_id)
    )

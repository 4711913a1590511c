"""Counting sign-in attempts in the database, so every server process counts the same ones,
and remembering the browsers that signed a clinician in before.

An attempt is counted when it starts, before the slow password check, in one statement that
adds it to its key's window or starts a new window (`count_attempt`): fifty concurrent
guesses, across any number of processes, are fifty counts. A success takes its own count
back (`uncount`): what stays counted are failures, until their window ends.
"""

import hashlib
import time
from datetime import timedelta

from sqlalchemy import case, delete, select, update
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.orm import Session

from storage.models import KnownDevice, SignInCount
from storage.types import utcnow

KNOWN_DEVICE_DAYS = 90
"""A browser that has not signed in for this long is a stranger again."""


def digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def count_attempt(db: Session, key: str, attempts: int, window_s: float) -> float:
    """Count an attempt of `key` (its digest is stored) and return 0, or, past `attempts` in
    the window, the seconds until the window ends. In one statement: a new key or an ended
    window starts at 1; below the limit the count rises; at it, it stays one past the limit
    (refused), whatever number of refused attempts follow."""
    now = time.time()
    row = db.execute(
        select(SignInCount.window_started_s, SignInCount.attempts).where(
            SignInCount.key == digest(key)
        )
    ).first()
    if row is not None and row.attempts > attempts and row.window_started_s > now - window_s:
        return row.window_started_s + window_s - now  # refused again: nothing to write
    stale = SignInCount.window_started_s <= now - window_s
    insert = (postgresql if db.bind.dialect.name == "postgresql" else sqlite).insert
    statement = insert(SignInCount).values(key=digest(key), window_started_s=now, attempts=1)
    statement = statement.on_conflict_do_update(
        index_elements=[SignInCount.key],
        set_={
            "attempts": case(
                (stale, 1),
                (SignInCount.attempts >= attempts, attempts + 1),
                else_=SignInCount.attempts + 1,
            ),
            "window_started_s": case((stale, now), else_=SignInCount.window_started_s),
        },
    ).returning(SignInCount.window_started_s, SignInCount.attempts)
    started, counted = db.execute(statement).one()
    return 0.0 if counted <= attempts else max(started + window_s - now, 0.001)


def uncount(db: Session, key: str) -> None:
    """Take back one attempt of `key` (it signed in: only failures stay counted)."""
    db.execute(
        update(SignInCount)
        .where(SignInCount.key == digest(key), SignInCount.attempts > 0)
        .values(attempts=SignInCount.attempts - 1)
    )


def forget_ended_windows(db: Session, window_s: float) -> None:
    db.execute(delete(SignInCount).where(SignInCount.window_started_s <= time.time() - window_s))


def known_device_of(db: Session, device: str) -> int | None:
    """The clinician a browser's device cookie signed in before (recently), else None."""
    cutoff = utcnow() - timedelta(days=KNOWN_DEVICE_DAYS)
    return db.scalar(
        select(KnownDevice.clinician_id).where(
            KnownDevice.device == digest(device), KnownDevice.signed_in_at > cutoff
        )
    )


def remember_device(db: Session, device: str, clinician_id: int) -> None:
    """The browser with cookie `device` signed `clinician_id` in now."""
    known = db.get(KnownDevice, digest(device))
    if known is None:
        db.add(KnownDevice(device=digest(device), clinician_id=clinician_id))
    else:
        known.clinician_id, known.signed_in_at = clinician_id, utcnow()
    cutoff = utcnow() - timedelta(days=KNOWN_DEVICE_DAYS)
    db.execute(delete(KnownDevice).where(KnownDevice.signed_in_at <= cutoff))
    db.flush()

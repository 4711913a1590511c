"""The 3D view's key: a signed token in the viewer's path that opens one session's live scene
for one clinician's sign-in, for a few minutes.

The viser port has no sign-in of its own and a browser frame cannot send a bearer header, so
the key travels in the viewer's path (``/session/<id>/<key>``). It carries the clinician, the
sign-in it was minted from (its token id and generation) and an expiry, and is signed with a
key of its own (never a sign-in token, never a replay link). It opens a viewer while it has
not expired and that sign-in still stands (`storage.sign_in_ended`); an open viewer is closed
when the sign-in is revoked (`backend.live.revocation`).
"""

import dataclasses
from datetime import UTC, datetime, timedelta

import jwt
from sqlalchemy.orm import Session

import storage

ALGORITHM = "HS256"
MINUTES = 10
"""How long a key opens a viewer (the dashboard asks for a new one before then)."""


@dataclasses.dataclass(frozen=True)
class ViewKey:
    clinician_id: int
    session_id: int
    token_id: str
    """The sign-in the key was minted from."""
    generation: int


def _signing_key(key: str) -> str:
    return f"{key}:view"


def issue(view: ViewKey, key: str, minutes: int = MINUTES) -> str:
    now = datetime.now(UTC)
    claims = {
        "sub": str(view.clinician_id),
        "session": view.session_id,
        "sid": view.token_id,
        "gen": view.generation,
        "iat": now,
        "exp": now + timedelta(minutes=minutes),
    }
    return jwt.encode(claims, _signing_key(key), algorithm=ALGORITHM)


def read(token: str, session_id: int, key: str) -> ViewKey | None:
    """What a key says, if it is genuine, unexpired and opens this session; None otherwise."""
    try:
        claims = jwt.decode(
            token,
            _signing_key(key),
            algorithms=[ALGORITHM],
            options={"require": ["exp", "sub", "session", "sid", "gen"]},
        )
    except jwt.InvalidTokenError:
        return None
    sub, token_id, generation = claims["sub"], claims["sid"], claims["gen"]
    if claims["session"] != session_id or not (isinstance(sub, str) and sub.isdigit()):
        return None
    if not isinstance(token_id, str) or type(generation) is not int:
        return None
    return ViewKey(int(sub), session_id, token_id, generation)


def still_valid(db: Session, view: ViewKey) -> bool:
    """The key's sign-in stands (an active clinician, not signed out, not ended since) and the
    session is of the clinician's clinic."""
    clinician = db.get(storage.Clinician, view.clinician_id)
    if clinician is None or storage.sign_in_ended(db, clinician, view.generation, view.token_id):
        return False
    try:
        storage.get_session(db, view.session_id, clinic_id=clinician.clinic_id)
    except storage.NotFound:
        return False
    return True

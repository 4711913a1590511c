"""Clinicians' bearer tokens (signed JWTs that expire), the sign-in limit (counted in the
database), and the small pools that count sign-in attempts and hash passwords."""

import asyncio
import dataclasses
import secrets
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from datetime import UTC, datetime, timedelta
from functools import partial
from typing import Any, TypeVar

import jwt
from fastapi import Request, status
from fastapi.concurrency import run_in_threadpool
from sqlalchemy.orm import Session

import storage
from backend.api.errors import ApiError
from backend.contracts import ErrorCode
from backend.schemas import MAX_ID
from storage import Clinician

ALGORITHM = "HS256"
T = TypeVar("T")


class InvalidToken(Exception):
    """The token is malformed, forged or expired; `code` says which, for the client."""

    def __init__(self, code: ErrorCode, message: str) -> None:
        super().__init__(message)
        self.code = code


@dataclasses.dataclass(frozen=True)
class SignIn:
    """What a clinician's token says: who, which token, of which sign-in generation, until
    when (`storage.sign_ins` ends a token or a generation early)."""

    clinician_id: int
    token_id: str
    generation: int
    expires_at: datetime


def issue_token(clinician_id: int, generation: int, key: str, minutes: int) -> str:
    now = datetime.now(UTC)
    claims = {
        "sub": str(clinician_id),
        "jti": secrets.token_urlsafe(16),
        "gen": generation,
        "iat": now,
        "exp": now + timedelta(minutes=minutes),
    }
    return jwt.encode(claims, key, algorithm=ALGORITHM)


def token_sign_in(token: str, key: str) -> SignIn:
    """The sign-in a token carries; `InvalidToken` says why it is not accepted."""
    try:
        claims = jwt.decode(token, key, algorithms=[ALGORITHM], options={"require": ["exp", "sub"]})
    except jwt.ExpiredSignatureError:
        raise InvalidToken(
            ErrorCode.sign_in_expired, "your sign-in has expired: sign in again"
        ) from None
    except jwt.InvalidTokenError:
        raise InvalidToken(ErrorCode.sign_in_invalid, "not a valid sign-in token") from None
    token_id, generation = claims.get("jti"), claims.get("gen")
    if not (isinstance(token_id, str) and 0 < len(token_id) <= 64):
        raise InvalidToken(ErrorCode.sign_in_invalid, "not a valid sign-in token")
    if isinstance(generation, bool) or not isinstance(generation, int):
        raise InvalidToken(ErrorCode.sign_in_invalid, "not a valid sign-in token")
    return SignIn(
        clinician_id=_clinician_id(claims["sub"], ErrorCode.sign_in_invalid),
        token_id=token_id,
        generation=generation,
        expires_at=datetime.fromtimestamp(claims["exp"], UTC),
    )


def _clinician_id(sub: object, code: str) -> int:
    """A token's subject as a clinician id; a signed token with another subject is refused
    like a forged one."""
    if not (isinstance(sub, str) and sub.isascii() and sub.isdigit() and 1 <= int(sub) <= MAX_ID):
        raise InvalidToken(code, "not a valid token")
    return int(sub)


@dataclasses.dataclass(frozen=True)
class SignInLimit:
    """At most `attempts` sign-in attempts per email and client address (or per account, from
    the browsers that signed it in before) in `window_s` seconds, and at most
    `address_attempts` per client address for every email together. Counted in the database
    (`storage.sign_in_limits`), so every server process counts the same attempts.

    A success takes back its own attempt and nothing more: failures stay counted for their
    window. One email may be the account of several clinics, and a failure cannot say whose
    password it guessed: were a success to clear the count, one clinic's clinician (or admin,
    who sets that account's password) could sign in between guesses at another clinic's
    account of the same email, for ever.

    A browser that signed this clinician in before (its device cookie, `DEVICE_COOKIE`) is
    counted on its own: strangers' guesses, even from the same address, never lock it out;
    its own wrong guesses do (the account's browsers together, so making browsers known buys
    no fresh attempts).
    """

    attempts: int
    address_attempts: int
    window_s: float

    def keys(self, db: Session, email: str, client: str, device: str) -> list[tuple[str, int]]:
        """The keys an attempt is counted against, each with its limit."""
        known = storage.sign_in_limits.known_device_of(db, device) if device else None
        forms = storage.sign_in_forms(email)
        if known is not None and storage.get_clinician(db, known).email in forms:
            return [(f"known-browsers|{known}", self.attempts)]
        # the address first: once it is refused, a flood's attempts are refused without a write
        account = f"{storage.sign_in_email(email)}|{client}"
        return [(f"address|{client}", self.address_attempts), (account, self.attempts)]

    def attempt(self, db: Session, keys: list[tuple[str, int]]) -> float:
        """Count an attempt against every key and return 0, or the seconds until the first
        refusing key's window ends. Committed at once: another process's next attempt sees
        it."""
        for key, limit in keys:
            wait = storage.sign_in_limits.count_attempt(db, key, limit, self.window_s)
            if wait > 0:
                db.commit()
                return wait
        db.commit()
        return 0.0

    def succeeded(self, db: Session, keys: list[tuple[str, int]]) -> None:
        """Take the successful attempt back from every key; their failures stay counted."""
        for key, _ in keys:
            storage.sign_in_limits.uncount(db, key)
        storage.sign_in_limits.forget_ended_windows(db, self.window_s)
        db.commit()


DEVICE_COOKIE = "synergyfit_device"
"""A random value the browser keeps after a sign-in (HttpOnly, SameSite=Strict, for
``/api/auth`` only): the server knows its digest and whom it signed in."""


def _link_key(key: str) -> str:
    """Links are signed with a key of their own, so a link is never a sign-in token."""
    return f"{key}:link"


def issue_link(what: str, session_id: int, clinician_id: int, key: str, minutes: int) -> str:
    """A signed, expiring token that opens one thing (`what`) of one session, for a URL
    opened in a browser tab, which cannot send a bearer header."""
    now = datetime.now(UTC)
    claims = {
        "sub": str(clinician_id),
        "what": what,
        "session": session_id,
        "iat": now,
        "exp": now + timedelta(minutes=minutes),
    }
    return jwt.encode(claims, _link_key(key), algorithm=ALGORITHM)


def link_clinician_id(token: str, what: str, session_id: int, key: str) -> int:
    """The clinician a link was issued to, if it opens `what` of this session and has not
    expired; `InvalidToken` otherwise."""
    try:
        claims = jwt.decode(
            token, _link_key(key), algorithms=[ALGORITHM], options={"require": ["exp", "sub"]}
        )
    except jwt.ExpiredSignatureError:
        raise InvalidToken(ErrorCode.link_expired, "this link has expired: open it again") from None
    except jwt.InvalidTokenError:
        raise InvalidToken(ErrorCode.link_invalid, "not a valid link") from None
    if claims.get("what") != what or claims.get("session") != session_id:
        raise InvalidToken(ErrorCode.link_invalid, "this link opens something else")
    return _clinician_id(claims["sub"], ErrorCode.link_invalid)


class Busy(Exception):
    """More password checks are waiting than the pool queues: try again in a moment."""


class BoundedPool:
    """`workers` threads of its own for one kind of sign-in work, with at most `queue` jobs
    waiting: password hashing (argon2id: tens of milliseconds of CPU and 64 MiB each), and
    counting attempts in the database (a write each, behind the database's write lock).

    Run in the shared thread pool, a flood of sign-ins took every thread and core the live
    path needs (a device waited 10 s for an acknowledgement); here it waits for, or is
    refused by, these pools alone.
    """

    def __init__(self, workers: int, queue: int, name: str) -> None:
        self._executor = ThreadPoolExecutor(workers, thread_name_prefix=name)
        self._capacity = workers + queue
        self._taken = 0

    async def run(self, check: Callable[..., T], *args: Any) -> T:
        """`check(*args)` on the pool; `Busy` at once when the queue is full."""
        if self._taken >= self._capacity:
            raise Busy("too many sign-ins at once: try again in a moment")
        self._taken += 1
        try:
            return await asyncio.get_running_loop().run_in_executor(self._executor, check, *args)
        finally:
            self._taken -= 1

    def stop(self) -> None:
        self._executor.shutdown(wait=True, cancel_futures=True)


def _counted(request: Request, email: str) -> tuple[list[tuple[str, int]], float]:
    """Count a sign-in attempt (its own database session, committed at once): its keys, and
    0 or the seconds to wait."""
    limit: SignInLimit = request.app.state.sign_in_limit
    client = request.client.host if request.client else ""
    device = request.cookies.get(DEVICE_COOKIE, "")[:64]
    with request.app.state.open_db() as db:
        keys = limit.keys(db, email, client, device)
        return keys, limit.attempt(db, keys)


def _cleared(request: Request, keys: list[tuple[str, int]]) -> None:
    with request.app.state.open_db() as db:
        request.app.state.sign_in_limit.succeeded(db, keys)


async def checked_password(
    request: Request, db: Session, email: str, password: str, clinic_id: int | None = None
) -> Clinician:
    """The clinician whose email and password these are (in clinic `clinic_id`, when given),
    for a sign-in or any action that asks for the password again.

    An attempt counts against the sign-in limit (`SignInLimit`) before the password is
    checked (429 past it); the count and the check each wait in a pool of their own, never in
    the live path's threads (503 when one is full); a wrong email or password is a 401. When
    they are the email and password of accounts in several clinics, a 409 ``clinic-needed``
    names those clinics (to the one person who knows that password) and nothing more.
    """
    counts, passwords = request.app.state.sign_in_counts, request.app.state.passwords
    try:
        keys, wait = await counts.run(_counted, request, email)
    except Busy as error:
        raise _busy(error) from None
    if wait > 0:
        seconds = int(wait) + 1
        raise ApiError(
            status.HTTP_429_TOO_MANY_REQUESTS,
            ErrorCode.too_many_sign_ins,
            f"too many failed sign-ins: try again in {seconds} s",
            {"Retry-After": str(seconds)},
            retry_after_s=seconds,
        )
    try:
        accounts = await passwords.run(
            partial(storage.authenticate, clinic_id=clinic_id), db, email, password
        )
    except Busy as error:
        raise _busy(error) from None
    if not accounts:
        raise ApiError(
            status.HTTP_401_UNAUTHORIZED, ErrorCode.wrong_credentials, "wrong email or password"
        )
    await run_in_threadpool(_cleared, request, keys)
    if len(accounts) > 1:
        raise ApiError(
            status.HTTP_409_CONFLICT,
            ErrorCode.clinic_needed,
            "you have an account in more than one clinic: say which to sign in to",
            clinics=await run_in_threadpool(_clinics_of, db, accounts),
        )
    return accounts[0]


def _clinics_of(db: Session, accounts: list[Clinician]) -> list[dict[str, Any]]:
    """The accounts' clinics, by name."""
    clinics = [storage.get_clinic(db, account.clinic_id) for account in accounts]
    return [{"id": c.id, "name": c.name} for c in sorted(clinics, key=lambda c: (c.name, c.id))]


def _busy(error: Busy) -> ApiError:
    retry = {"Retry-After": "1"}
    return ApiError(status.HTTP_503_SERVICE_UNAVAILABLE, ErrorCode.sign_ins_busy, str(error), retry)

"""Clinicians' bearer tokens (signed JWTs that expire), the sign-in rate limit, and the small
pool that hashes passwords."""

import asyncio
import threading
import time
from collections import defaultdict, deque
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from datetime import UTC, datetime, timedelta
from typing import Any, TypeVar

import jwt

from backend.schemas import MAX_ID

ALGORITHM = "HS256"
T = TypeVar("T")


class InvalidToken(Exception):
    """The token is malformed, forged or expired; `code` says which, for the client."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code


def issue_token(clinician_id: int, key: str, minutes: int) -> str:
    now = datetime.now(UTC)
    claims = {"sub": str(clinician_id), "iat": now, "exp": now + timedelta(minutes=minutes)}
    return jwt.encode(claims, key, algorithm=ALGORITHM)


def token_clinician_id(token: str, key: str) -> int:
    """The clinician a token was issued to; `InvalidToken` says why it is not accepted."""
    try:
        claims = jwt.decode(token, key, algorithms=[ALGORITHM], options={"require": ["exp", "sub"]})
    except jwt.ExpiredSignatureError:
        raise InvalidToken("sign-in-expired", "your sign-in has expired: sign in again") from None
    except jwt.InvalidTokenError:
        raise InvalidToken("sign-in-invalid", "not a valid sign-in token") from None
    return _clinician_id(claims["sub"], "sign-in-invalid")


def _clinician_id(sub: object, code: str) -> int:
    """A token's subject as a clinician id; a signed token with another subject is refused
    like a forged one."""
    if not (isinstance(sub, str) and sub.isascii() and sub.isdigit() and 1 <= int(sub) <= MAX_ID):
        raise InvalidToken(code, "not a valid token")
    return int(sub)


class SignInLimiter:
    """At most `attempts` sign-in attempts per key (email and client address) in `window_s`
    seconds, a success clearing the count.

    An attempt is counted when it starts (`attempt`), before the slow password check: counted
    only once it failed, fifty concurrent guesses would all be checked before the first one
    counted.
    """

    def __init__(self, attempts: int, window_s: float) -> None:
        self.attempts, self.window_s = attempts, window_s
        self._attempts: dict[str, deque[float]] = defaultdict(deque)
        self._lock = threading.Lock()

    def attempt(self, key: str) -> float:
        """Count an attempt of `key` and return 0, or refuse it (counting nothing) and return
        the seconds until `key` may try again."""
        with self._lock:
            recent = self._recent(key)
            if len(recent) >= self.attempts:
                return recent[0] + self.window_s - time.monotonic()
            recent.append(time.monotonic())
            return 0.0

    def succeeded(self, key: str) -> None:
        with self._lock:
            self._attempts.pop(key, None)

    def _recent(self, key: str) -> deque[float]:
        recent = self._attempts[key]
        while recent and recent[0] < time.monotonic() - self.window_s:
            recent.popleft()
        return recent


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
        raise InvalidToken("link-expired", "this link has expired: open it again") from None
    except jwt.InvalidTokenError:
        raise InvalidToken("link-invalid", "not a valid link") from None
    if claims.get("what") != what or claims.get("session") != session_id:
        raise InvalidToken("link-invalid", "this link opens something else")
    return _clinician_id(claims["sub"], "link-invalid")


class Busy(Exception):
    """More password checks are waiting than the pool queues: try again in a moment."""


class PasswordPool:
    """Password hashing (argon2id: tens of milliseconds of CPU and 64 MiB each) on `workers`
    threads of its own, with at most `queue` checks waiting.

    Run in the shared thread pool, a flood of sign-ins took every thread and core the live
    path needs (a device waited 10 s for an acknowledgement); here it waits for, or is
    refused by, this pool alone.
    """

    def __init__(self, workers: int, queue: int) -> None:
        self._executor = ThreadPoolExecutor(workers, thread_name_prefix="password")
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

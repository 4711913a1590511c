"""Clinicians' bearer tokens (signed JWTs that expire) and the sign-in rate limit."""

import threading
import time
from collections import defaultdict, deque
from datetime import UTC, datetime, timedelta

import jwt

ALGORITHM = "HS256"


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
        claims = jwt.decode(token, key, algorithms=[ALGORITHM], options={"require": ["exp"]})
    except jwt.ExpiredSignatureError:
        raise InvalidToken("sign-in-expired", "your sign-in has expired: sign in again") from None
    except jwt.InvalidTokenError:
        raise InvalidToken("sign-in-invalid", "not a valid sign-in token") from None
    return int(claims["sub"])


class SignInLimiter:
    """At most `attempts` failures per key (email and client address) in `window_s` seconds."""

    def __init__(self, attempts: int, window_s: float) -> None:
        self.attempts, self.window_s = attempts, window_s
        self._failures: dict[str, deque[float]] = defaultdict(deque)
        self._lock = threading.Lock()

    def retry_after(self, key: str) -> float:
        """Seconds until `key` may try again; 0 when it may now."""
        with self._lock:
            failures = self._recent(key)
            if len(failures) < self.attempts:
                return 0.0
            return failures[0] + self.window_s - time.monotonic()

    def failed(self, key: str) -> None:
        with self._lock:
            self._recent(key).append(time.monotonic())

    def succeeded(self, key: str) -> None:
        with self._lock:
            self._failures.pop(key, None)

    def _recent(self, key: str) -> deque[float]:
        failures = self._failures[key]
        while failures and failures[0] < time.monotonic() - self.window_s:
            failures.popleft()
        return failures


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
            token, _link_key(key), algorithms=[ALGORITHM], options={"require": ["exp"]}
        )
    except jwt.ExpiredSignatureError:
        raise InvalidToken("link-expired", "this link has expired: open it again") from None
    except jwt.InvalidTokenError:
        raise InvalidToken("link-invalid", "not a valid link") from None
    if claims.get("what") != what or claims.get("session") != session_id:
        raise InvalidToken("link-invalid", "this link opens something else")
    return int(claims["sub"])

"""Clinicians' bearer tokens (signed JWTs that expire) and the sign-in rate limit."""

import threading
import time
from collections import defaultdict, deque
from datetime import UTC, datetime, timedelta

import jwt

ALGORITHM = "HS256"


class InvalidToken(Exception):
    """The token is malformed, forged or expired."""


def issue_token(clinician_id: int, key: str, minutes: int) -> str:
    now = datetime.now(UTC)
    claims = {"sub": str(clinician_id), "iat": now, "exp": now + timedelta(minutes=minutes)}
    return jwt.encode(claims, key, algorithm=ALGORITHM)


def token_clinician_id(token: str, key: str) -> int:
    """The clinician a token was issued to; `InvalidToken` says why it is not accepted."""
    try:
        claims = jwt.decode(token, key, algorithms=[ALGORITHM], options={"require": ["exp"]})
    except jwt.ExpiredSignatureError:
        raise InvalidToken("your sign-in has expired: sign in again") from None
    except jwt.InvalidTokenError:
        raise InvalidToken("not a valid sign-in token") from None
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

"""Open WebSockets by the grant that let them in, so revoking a grant closes them at once.

A socket is authorised when it connects; what it streams afterwards would outlive a
replaced device token or a deactivated account. Each socket handler holds an `asyncio.Event`
per connection (`held`) and ends, with close code 4401, when its grant is revoked.
"""

import asyncio
from collections import defaultdict
from collections.abc import Hashable, Iterator
from contextlib import contextmanager

REVOKED = 4401
"""Close code of a socket whose token or account was revoked (the code of a refused token)."""


def device(session_id: int) -> tuple[str, int]:
    """The grant of a session's device token (replaced by the next one issued)."""
    return ("device", session_id)


def clinician(clinician_id: int) -> tuple[str, int]:
    """The grant of a clinician's sign-in (revoked by deactivation)."""
    return ("clinician", clinician_id)


class Revocations:
    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop
        self._held: dict[Hashable, set[asyncio.Event]] = defaultdict(set)

    @contextmanager
    def held(self, grant: Hashable) -> Iterator[asyncio.Event]:
        """An event set when `grant` is revoked while the caller's socket is open."""
        revoked = asyncio.Event()
        self._held[grant].add(revoked)
        try:
            yield revoked
        finally:
            self._held[grant].discard(revoked)
            if not self._held[grant]:
                del self._held[grant]

    def revoke(self, grant: Hashable) -> None:
        """Close every socket holding `grant`; callable from any thread (a route's)."""
        self._loop.call_soon_threadsafe(self._revoke, grant)

    def _revoke(self, grant: Hashable) -> None:
        for revoked in self._held.get(grant, ()):
            revoked.set()

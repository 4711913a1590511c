"""Open WebSockets by the grants that let them in, so revoking a grant closes them at once, in
every server process.

A socket is authorised when it connects; what it streams afterwards would outlive a
replaced device token, a signed-out token or an ended account. Each socket handler holds an
`asyncio.Event` per connection (`held`) and ends, with `CloseCode.not_signed_in`, when one of its
grants is revoked. A revocation is announced inside the transaction that makes it (`announce`):
PostgreSQL delivers it to every process when that commits (`storage.notify`), and each
process's listener passes it to its `Revocations` (`grant_of`); this process revokes at once.
"""

import asyncio
import json
from collections import defaultdict
from collections.abc import Callable, Hashable, Iterator
from contextlib import contextmanager

from sqlalchemy.orm import Session

import storage

Grant = tuple[str, int | str]
_ANNOUNCED = '{"revoke": '


def device(session_id: int) -> Grant:
    """The grant of a session's device token (replaced by the next one issued)."""
    return ("device", session_id)


def clinician(clinician_id: int) -> Grant:
    """Every sign-in of a clinician (ended by deactivation, reactivation, a password reset)."""
    return ("clinician", clinician_id)


def sign_in(token_id: str) -> Grant:
    """One sign-in token (ended by signing out)."""
    return ("sign-in", token_id)


def announce(db: Session, grant: Grant) -> None:
    """Tell every other process to revoke `grant` when the caller's transaction commits."""
    storage.notify.announce(db, json.dumps({"revoke": list(grant)}))


def grant_of(message: str) -> Grant | None:
    """The grant an announced message revokes; None for any other message."""
    if not message.startswith(_ANNOUNCED):
        return None
    kind, key = json.loads(message)["revoke"]
    return (kind, key)


class Revocations:
    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop
        self._held: dict[Hashable, set[asyncio.Future[None]]] = defaultdict(set)
        self._listeners: list[Callable[[Grant], None]] = []

    def on_revoke(self, listener: Callable[[Grant], None]) -> None:
        """Also tell `listener` of every revocation, in the revoking thread (the 3D view closes
        its viewers there: they are not this loop's sockets)."""
        self._listeners.append(listener)

    @contextmanager
    def held(self, *grants: Grant) -> Iterator[asyncio.Future[None]]:
        """A future done when one of `grants` is revoked while the caller's socket is open
        (awaitable beside the socket's own reads, as it is; cancelled when the socket ends)."""
        revoked = self._loop.create_future()
        for grant in grants:
            self._held[grant].add(revoked)
        try:
            yield revoked
        finally:
            revoked.cancel()
            for grant in grants:
                self._held[grant].discard(revoked)
                if not self._held[grant]:
                    del self._held[grant]

    def revoke(self, grant: Grant) -> None:
        """Close every socket of this process holding `grant`; callable from any thread."""
        for listener in self._listeners:
            listener(grant)
        self._loop.call_soon_threadsafe(self._revoke, grant)

    def _revoke(self, grant: Grant) -> None:
        for revoked in self._held.get(grant, ()):
            if not revoked.done():
                revoked.set_result(None)

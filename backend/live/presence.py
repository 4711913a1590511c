"""Device presence on this process: the task WebSockets each session has open, and when its
device was last seen (a REST device's request, or a task socket closing).

A WebSocket device is present while its socket is open. A device with no open connection is
present while it keeps asking: within `REST_SEEN_S` of its last request, or of its socket's
close while the session waits for Start or Resume. docs/device-protocol.md asks a waiting
device to ask again every second or two: a REST device polls its next reach, a WebSocket
device (`synergyfit device`) reconnects, hears the session is still waiting, and closes;
either way it stays shown as connected.
"""

import threading
import time
from collections import Counter
from collections.abc import Callable

REST_SEEN_S = 5.0


class Presence:
    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self._devices: Counter[int] = Counter()
        self._polled: dict[int, float] = {}  # session → when its device was last seen
        self._clock = clock
        self._lock = threading.Lock()

    def connected(self, session_id: int, change: int) -> None:
        """A device connected (+1) or went away (−1)."""
        with self._lock:
            self._devices[session_id] += change
            if self._devices[session_id] <= 0:
                del self._devices[session_id]

    def polled(self, session_id: int) -> bool:
        """The session's device was seen now (a REST request, a socket closing); True when it
        was not being watched (its first request, or its first after falling silent)."""
        with self._lock:
            new = session_id not in self._polled
            self._polled[session_id] = self._clock()
            return new

    def silent_in(self, session_id: int) -> float:
        """Seconds until the session's REST device counts as gone; 0 once it has (it is then
        no longer watched)."""
        with self._lock:
            last = self._polled.get(session_id)
            left = 0.0 if last is None else last + REST_SEEN_S - self._clock()
            if left <= 0:
                self._polled.pop(session_id, None)
            return max(left, 0.0)

    def __len__(self) -> int:
        """Sessions with a device connected here or a REST device being watched."""
        with self._lock:
            return len(self._devices.keys() | self._polled.keys())

    def __contains__(self, session_id: int) -> bool:
        """Whether a device of the session is connected here, or its REST device was seen."""
        with self._lock:
            last = self._polled.get(session_id)
            recent = last is not None and self._clock() - last < REST_SEEN_S
            return session_id in self._devices or recent

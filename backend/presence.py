"""Device presence: how many task connections each session has on this process."""

import threading
from collections import Counter


class Presence:
    def __init__(self) -> None:
        self._devices: Counter[int] = Counter()
        self._lock = threading.Lock()

    def connected(self, session_id: int, change: int) -> None:
        """A device connected (+1) or went away (−1)."""
        with self._lock:
            self._devices[session_id] += change
            if self._devices[session_id] <= 0:
                del self._devices[session_id]

    def __contains__(self, session_id: int) -> bool:
        """Whether a device of the session is connected here."""
        return session_id in self._devices

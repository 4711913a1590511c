"""Device presence: a WebSocket device while its socket is open, a REST device (or a
WebSocket device between its connections) while it keeps asking.
The clock is passed in; nothing sleeps."""

from backend.live.presence import REST_SEEN_S, Presence


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_a_rest_device_is_present_while_it_asks_and_gone_after_its_silence():
    clock = Clock()
    presence = Presence(clock)
    assert 7 not in presence
    assert presence.polled(7) is True  # first seen: its watchers hear
    assert 7 in presence
    clock.now += REST_SEEN_S - 1
    assert presence.polled(7) is False  # still watched: nothing new to tell
    assert presence.silent_in(7) == REST_SEEN_S
    clock.now += REST_SEEN_S - 0.5
    assert 7 in presence and presence.silent_in(7) == 0.5
    clock.now += 0.5
    assert 7 not in presence
    assert presence.silent_in(7) == 0.0  # gone, and forgotten
    assert presence.polled(7) is True  # back: heard again
    assert 8 not in presence


def test_a_websocket_device_is_present_while_connected_whatever_rest_says():
    clock = Clock()
    presence = Presence(clock)
    presence.connected(3, +1)
    presence.connected(3, +1)
    presence.connected(3, -1)
    assert 3 in presence
    presence.polled(3)
    clock.now += 2 * REST_SEEN_S
    assert 3 in presence
    presence.connected(3, -1)
    assert 3 not in presence


def test_a_websocket_device_that_reconnects_to_ask_again_stays_present():
    clock = Clock()
    presence = Presence(clock)
    for _ in range(5):  # a waiting device: connects, hears "created", closes, asks again
        presence.connected(4, +1)
        presence.polled(4)  # what the live path notes when its socket closes
        presence.connected(4, -1)
        assert 4 in presence
        clock.now += 1.0
    clock.now += REST_SEEN_S
    assert 4 not in presence

"""What the live path keeps warm: a session created in this process has its personalizer
ready at its first reach, on exactly the state its row holds."""

import json

import storage
from backend.live import step, warm
from tests.helpers import connected_session


def test_a_created_session_is_warm_at_its_first_reach_on_the_state_its_row_holds(
    client, auth, patient
):
    session_id, _ = connected_session(client, auth, patient, iterations=5)
    live = client.app.state.live
    with storage.connect(client.app.state.open_db.kw["bind"]) as raw:
        session = storage.read_session(raw, session_id)
    text, kept = live.warm._personalizers[session_id]
    assert text == session.personalizer_state  # the first reach finds it: a hit, not a miss
    assert live.warm.personalizer(session) is kept
    rebuilt = warm.resumed(session, json.loads(session.personalizer_state))
    assert type(kept) is type(rebuilt) and kept.settings == rebuilt.settings
    assert kept.changing_state == rebuilt.changing_state
    for score in (93.5, 101.25, 97.0):
        assert kept.update(score) == rebuilt.update(score)
        assert step.encode(kept.changing_state) == step.encode(rebuilt.changing_state)

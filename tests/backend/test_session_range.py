"""A session's own safe range and step: defaults, refusals, stored once, and respected by the
personalizer, the hold, the verdict, the reports' figures and the 3D view's title."""

import itertools

import pytest
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session

import storage
from backend.views import scene
from backend.views.reports import data, figures
from personalizer import base, task
from tests.helpers import session_in

DEVICE_REACH = {"end_error_cm": 1.0, "reach_time_s": 1.2}


def drive(client: TestClient, auth: dict, session_id: int) -> dict:
    """Start a simulated session and wait until it has ended."""
    assert client.post(f"/api/sessions/{session_id}/start", headers=auth).status_code == 200
    return session_in(client, auth, session_id, "finished", timeout_s=120)


def iterations_of(client: TestClient, auth: dict, session_id: int) -> list[dict]:
    return client.get(f"/api/sessions/{session_id}/iterations", headers=auth).json()


def create(client: TestClient, auth: dict, patient: dict, **body) -> dict:
    response = client.post(
        f"/api/patients/{patient['id']}/sessions",
        json={"task": "simulated", "speed": 1000, "seed": 5, **body},
        headers=auth,
    )
    assert response.status_code == 201, response.text
    return response.json()


def test_a_session_gets_the_default_range_and_step(client, auth, patient) -> None:
    session = create(client, auth, patient)
    assert (session["theta_min"], session["theta_max"], session["max_step"]) == (0.8, 2.4, 0.1)
    again = client.get(f"/api/sessions/{session['id']}", headers=auth).json()
    assert (again["theta_min"], again["theta_max"], again["max_step"]) == (0.8, 2.4, 0.1)


def test_the_range_and_step_are_stored_once_on_the_session(client, auth, patient, db) -> None:
    body = {"theta_min": 1.2, "theta_max": 2.8, "max_step": 0.2, "start_theta": 1.5}
    session = create(client, auth, patient, **body)
    assert (session["theta_min"], session["theta_max"], session["max_step"]) == (1.2, 2.8, 0.2)
    row = storage.get_session(db, session["id"])
    assert (row.theta_min, row.theta_max, row.max_step) == (1.2, 2.8, 0.2)
    assert set(row.personalizer_settings).isdisjoint(base.RANGE_FIELDS)
    assert set(session["personalizer_settings"]).isdisjoint(base.RANGE_FIELDS)


@pytest.mark.parametrize(
    ("body", "code", "field"),
    [
        ({"theta_min": 0.4}, "invalid-input", "theta_min"),
        ({"theta_max": 3.1}, "invalid-input", "theta_max"),
        ({"max_step": 0.3}, "invalid-input", "max_step"),
        ({"max_step": 0}, "invalid-input", "max_step"),
        ({"theta_min": 2.0, "theta_max": 2.0}, "invalid-range", None),
        ({"theta_min": 2.2, "theta_max": 1.6}, "invalid-range", None),
        ({"theta_min": 1.2, "theta_max": 2.0, "start_theta": 1.0}, "invalid-range", None),
        ({"theta_max": 2.0, "start_theta": 2.3}, "invalid-range", None),
        ({"personalizer_settings": {"theta_min": 0.6}}, "invalid-settings", None),
        ({"personalizer_settings": {"max_step": 0.2}}, "invalid-settings", None),
    ],
)
def test_a_range_outside_the_limits_is_refused_and_creates_nothing(
    client, auth, patient, body, code, field
) -> None:
    response = client.post(
        f"/api/patients/{patient['id']}/sessions", json={"task": "simulated", **body}, headers=auth
    )
    assert response.status_code == 422, response.text
    assert response.json()["code"] == code
    if field is not None:
        assert [e["loc"][-1] for e in response.json()["detail"]] == [field]
    else:
        assert response.json()["detail"]
    sessions = client.get(f"/api/patients/{patient['id']}/sessions", headers=auth).json()
    assert sessions == []


def test_the_limits_the_new_session_form_offers_are_the_servers(client, auth) -> None:
    limits = client.get("/api/safe-range", headers=auth).json()
    assert limits == {
        "theta_min": task.THETA_MIN,
        "theta_max": task.THETA_MAX,
        "max_step": task.MAX_STEP,
        "hard_theta_min": task.THETA_HARD_MIN,
        "hard_theta_max": task.THETA_HARD_MAX,
        "hard_max_step": task.HARD_MAX_STEP,
    }
    listed = client.get("/api/personalizers", headers=auth).json()
    names = {s["name"] for p in listed for s in p["settings"]}
    assert names.isdisjoint(base.RANGE_FIELDS)


@pytest.mark.parametrize("personalizer", ["bayes-quadratic", "grey-box", "bo"])
def test_every_personalizer_keeps_theta_in_the_sessions_range_at_its_step(
    client, auth, patient, personalizer
) -> None:
    """A narrow range away from the default and a larger step: every θ inside, every step
    within it, and the steps do use more than the default 0.1."""
    body = {"theta_min": 1.8, "theta_max": 2.9, "max_step": 0.2, "start_theta": 1.8}
    session = create(client, auth, patient, personalizer=personalizer, iterations=60, **body)
    drive(client, auth, session["id"])
    rows = iterations_of(client, auth, session["id"])
    thetas = [r["theta"] for r in rows]
    assert all(1.8 <= t <= 2.9 for t in thetas)
    steps = [abs(b - a) for a, b in itertools.pairwise(thetas)]
    assert max(steps) <= 0.2 + 1e-9
    if personalizer != "grey-box":  # the extremum seeker moves by its small dither
        assert max(steps) > 0.1 + 1e-9
        assert max(thetas) > task.THETA_MAX


def test_a_hold_is_inside_the_range_and_reached_at_the_sessions_step(client, auth, patient) -> None:
    body = {"task": "connected", "theta_min": 1.0, "theta_max": 2.8, "max_step": 0.25}
    response = client.post(f"/api/patients/{patient['id']}/sessions", json=body, headers=auth)
    session = response.json()
    sid = session["id"]
    token = client.post(f"/api/sessions/{sid}/device-token", headers=auth).json()["token"]
    device = {"Authorization": f"Bearer {token}"}
    assert client.post(f"/api/sessions/{sid}/start", headers=auth).status_code == 200
    outside = client.post(f"/api/sessions/{sid}/hold", json={"theta": 2.9}, headers=auth)
    assert (outside.status_code, outside.json()["code"]) == (422, "invalid-range")
    assert client.get(f"/api/sessions/{sid}", headers=auth).json()["held_theta"] is None
    held = client.post(f"/api/sessions/{sid}/hold", json={"theta": 2.7}, headers=auth)
    assert held.status_code == 200, held.text
    theta = session["theta"]
    for index in range(1, 9):
        answer = client.post(
            f"/api/sessions/{sid}/reaches",
            json={"iteration": index, **DEVICE_REACH},
            headers=device,
        ).json()
        assert abs(answer["theta"] - theta) <= 0.25 + 1e-9
        theta = answer["theta"]
    assert theta == pytest.approx(2.7)


def test_the_verdict_is_not_found_at_the_sessions_own_bound(client, auth, patient) -> None:
    """Subject A's best θ is near 1.6: kept to 1.8-2.4, the estimate rests on 1.8, and the
    verdict says the best θ may lie beyond that bound, the session's own; a session that stops
    when confident does not stop there."""
    body = {"theta_min": 1.8, "theta_max": 2.4, "start_theta": 2.0, "iterations": 80}
    session = create(client, auth, patient, stop_when_confident=True, **body)
    ended = drive(client, auth, session["id"])
    assert ended["end_reason"] == "planned"
    result = ended["result"]
    assert result["verdict"] == "not-found"
    assert "1.80" in result["reason"]
    assert result["theta"] >= 1.8


def test_reports_and_the_3d_view_draw_the_sessions_range(
    client, auth, patient, db: Session
) -> None:
    body = {"theta_min": 1.1, "theta_max": 2.7, "start_theta": 1.5, "iterations": 20}
    session = create(client, auth, patient, **body)
    drive(client, auth, session["id"])
    report = data.session_report(db, session["id"], data.Provenance("North", "a test"))
    assert report.bounds == (1.1, 2.7)
    axes = figures.theta_figure(report).axes[0]
    assert axes.get_ylim() == pytest.approx((1.0, 2.8))
    legend = [t.get_text() for t in figures.theta_figure(report).legends[0].get_texts()]
    assert "safe bounds [1.1, 2.7]" in legend
    _, title, _ = scene.session_info(db, session["id"])
    assert title.endswith("safe θ 1.1–2.7")
    pdf = client.get(f"/api/sessions/{session['id']}/report.pdf", headers=auth)
    assert pdf.status_code == 200


def test_a_session_says_where_its_limits_bind_its_personalizer(client, auth, patient) -> None:
    # paper-as-run ran with θ up to 2.6 and no step limit: the default session keeps it to
    # 2.4 and 0.1 a reach, and says so; the default personalizer is left as it is
    bound = create(client, auth, patient, personalizer="paper-as-run")
    assert bound["limits_that_bind"] == [
        "θ is kept at or below 2.4; the method on its own goes up to 2.6",
        "θ moves at most 0.1 a reach; the method alone has no step limit",
    ]
    client.post(f"/api/sessions/{bound['id']}/stop", headers=auth)
    wide = create(client, auth, patient, personalizer="paper-as-run", theta_max=2.6)
    assert wide["limits_that_bind"] == [
        "θ moves at most 0.1 a reach; the method alone has no step limit"
    ]
    client.post(f"/api/sessions/{wide['id']}/stop", headers=auth)
    assert create(client, auth, patient)["limits_that_bind"] == []

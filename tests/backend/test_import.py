"""Sessions recorded elsewhere, imported from a CSV file: a finished, read-only session with
its result, shown, exported, reported and decided on like any other; bad files refused with
the line that breaks them, never a 500."""

import csv
import io

import pytest
from fastapi.testclient import TestClient

from backend.views.reports import data, figures
from personalizer import recorded
from tests.helpers import ADMIN_PASSWORD, pdf_text
from tests.personalizer.sessions import sweep_csv


def send(client: TestClient, auth: dict, patient: dict, body: bytes | str, **query) -> object:
    return client.post(
        f"/api/patients/{patient['id']}/sessions/import",
        content=body.encode() if isinstance(body, str) else body,
        params=query,
        headers=auth | {"Content-Type": "text/csv"},
    )


def test_an_imported_file_becomes_a_finished_session_with_its_result(client, auth, patient) -> None:
    text = sweep_csv(theta_star=1.6).replace("theta,score\n", "theta,score,failed\n", 1)
    lines = text.splitlines()
    lines[5] = lines[5].split(",")[0] + ",,1"  # a failed reach, repeated
    response = send(client, auth, patient, "\n".join(lines) + "\n")
    assert response.status_code == 201, response.text
    session = response.json()
    assert (session["task"], session["state"], session["end_reason"]) == (
        "imported",
        "finished",
        "planned",
    )
    result = session["result"]
    assert abs(result["theta"] - 1.6) <= 0.1
    assert (result["scored_reaches"], result["repeated_reaches"]) == (79, 1)
    assert result["applied_range"] == [1.0, 2.2]
    assert (session["theta_min"], session["theta_max"]) == (0.8, 2.4)
    # the same numbers as `synergyfit analyse`
    expected = recorded.assess(recorded.replay(recorded.parse("\n".join(lines))))
    assert result["theta"] == pytest.approx(expected.theta)
    assert result["verdict"] == expected.verdict
    rows = client.get(f"/api/sessions/{session['id']}/iterations", headers=auth).json()
    assert len(rows) == 80
    assert [r["index"] for r in rows] == list(range(1, 81))
    assert rows[4]["discarded"] and rows[4]["score"] is None  # line 6: the 5th reach
    assert rows[-1]["theta"] == 2.2 and rows[-1]["theta_hat"] == pytest.approx(result["theta"])
    listed = client.get(f"/api/patients/{patient['id']}/sessions", headers=auth).json()
    assert [s["id"] for s in listed] == [session["id"]]


def test_an_imported_session_is_exported_reported_and_accepted_like_any_other(
    client, auth, patient, tmp_path
) -> None:
    session = send(client, auth, patient, sweep_csv(theta_star=1.5)).json()
    sid = session["id"]
    exported = client.get(f"/api/sessions/{sid}/export.csv", headers=auth)
    assert exported.status_code == 200
    table = list(csv.DictReader(io.StringIO(exported.text)))
    assert len(table) == 80 and float(table[0]["Theta used"]) == 1.0
    whole = client.get(f"/api/sessions/{sid}/export.json", headers=auth).json()
    assert whole["session"]["task_kind"] == "imported"
    pdf = client.get(f"/api/sessions/{sid}/report.pdf", headers=auth)
    assert pdf.status_code == 200
    words = " ".join(pdf_text(pdf.content, tmp_path).split())
    assert "imported: recorded by another system" in words
    assert "θ from 0.8 to 2.4, at most 0.1 a reach" in words
    assert client.get(f"/api/sessions/{sid}/fhir", headers=auth).status_code == 200
    link = client.post(f"/api/sessions/{sid}/replay-link", headers=auth).json()["url"]
    assert client.get(link).status_code == 200
    theta = (session["result"]["applied_range"][0] + 1.5) / 2
    signed = {"password": ADMIN_PASSWORD, "theta": theta, "override_reason": "seen by hand"}
    accepted = client.post(f"/api/sessions/{sid}/accept", json=signed, headers=auth)
    assert accepted.status_code == 200, accepted.text
    again = client.get(f"/api/patients/{patient['id']}", headers=auth).json()
    assert (again["personalized_theta"], again["personalized_session_id"]) == (theta, sid)
    patient_pdf = client.get(f"/api/patients/{patient['id']}/report.pdf", headers=auth)
    assert patient_pdf.status_code == 200 and patient_pdf.content.startswith(b"%PDF")


def test_a_cost_is_imported_as_its_negative(client, auth, patient, db) -> None:
    _, *rows = sweep_csv(theta_star=1.9).splitlines()
    costs = "theta,score\n" + "".join(
        f"{t},{150 - float(s)}\n" for t, s in (r.split(",") for r in rows)
    )
    session = send(client, auth, patient, costs, cost="true").json()
    assert abs(session["result"]["theta"] - 1.9) <= 0.1
    rows = client.get(f"/api/sessions/{session['id']}/iterations", headers=auth).json()
    assert rows[0]["score"] == pytest.approx(-float(costs.splitlines()[1].split(",")[1]))
    # the report's score plot holds them, though they are not the paper's 0-200
    report = data.session_report(db, session["id"], data.Provenance("North", "a test"))
    low, high = figures.score_figure(report).axes[0].get_ylim()
    assert low < min(r["score"] for r in rows) and max(r["score"] for r in rows) < high < 0


BAD_FILES = [
    (b"", 1),
    (b"1.0,50\n1.1,51\n", 1),
    (b"theta,cost\n1.0,50\n", 1),
    (b"theta,score\n1.0,50\n1.1,NaN\n", 3),
    (b"theta,score\n1.0,50\n1.1,inf\n", 3),
    (b"theta,score\n1.0,fifty\n", 2),
    (b"theta,score\n1.0,50\n0.2,50\n", 3),
    (b"theta,score\n", 2),
    (b"theta,score\n" + b"1.0,50\n" * 1001, 1002),
    (b"theta,score\n1.0,50\n\x89PNG\r\n\x1a\n\x00\x00", 3),
    (b"theta,score\n1.0,50\n\xc3\x28,1\n", 3),
    ("theta,score\n1.0,50\n".encode("utf-16"), 1),
    (b"theta,score\n1.0,50\n" + b"9" * (recorded.MAX_BYTES + 10), 3),
]
"""(body, the line its refusal names): no header, a missing column, NaN, inf, not a number,
θ outside the hard limits, no reach, too many, binary, not UTF-8, UTF-16, too large."""


def test_a_bad_file_is_a_422_naming_its_line_and_stores_nothing(client, auth, patient) -> None:
    for body, line in BAD_FILES:
        response = send(client, auth, patient, body)
        assert response.status_code == 422, (body[:40], response.text)
        error = response.json()
        assert (error["code"], error["line"]) == ("invalid-file", line), body[:40]
        assert error["detail"].startswith(f"line {line}: ")
    assert client.get(f"/api/patients/{patient['id']}/sessions", headers=auth).json() == []


def test_an_imported_session_is_read_only(client, auth, patient) -> None:
    sid = send(client, auth, patient, sweep_csv()).json()["id"]
    for action, body in (("start", None), ("hold", {"theta": 1.5}), ("pause", None)):
        response = client.post(f"/api/sessions/{sid}/{action}", json=body, headers=auth)
        assert response.status_code == 409, (action, response.text)
        assert (response.json()["code"], response.json()["state"]) == ("wrong-state", "finished")
    token = client.post(f"/api/sessions/{sid}/device-token", headers=auth).json()["token"]
    reach = client.post(
        f"/api/sessions/{sid}/reaches",
        json={"iteration": 81, "end_error_cm": 1.0, "reach_time_s": 1.0},
        headers={"Authorization": f"Bearer {token}"},
    )
    assert reach.status_code == 409
    assert reach.json()["code"] == "wrong-state"
    rows = client.get(f"/api/sessions/{sid}/iterations", headers=auth).json()
    assert len(rows) == 80


def test_an_archived_patient_gets_no_imported_session(client, auth, patient) -> None:
    client.post(f"/api/patients/{patient['id']}/archive", headers=auth)
    response = send(client, auth, patient, sweep_csv())
    assert (response.status_code, response.json()["code"]) == (409, "archived")


def test_a_session_is_imported_while_another_runs(client, auth, patient) -> None:
    """An imported session is finished at once: it never waits to start behind a live one."""
    body = {"task": "connected", "iterations": 20}
    live = client.post(f"/api/patients/{patient['id']}/sessions", json=body, headers=auth).json()
    assert client.post(f"/api/sessions/{live['id']}/start", headers=auth).status_code == 200
    response = send(client, auth, patient, sweep_csv())
    assert response.status_code == 201, response.text
    assert client.get(f"/api/sessions/{live['id']}", headers=auth).json()["state"] == "running"

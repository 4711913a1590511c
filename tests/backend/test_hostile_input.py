"""Hostile input: each gets a 4xx that says what was wrong, and the database is
row for row as before it; on SQLite and on PostgreSQL (where a NUL or an id past 2³¹ used to
be a 500)."""

from datetime import UTC, datetime, timedelta

import jwt
from fastapi.testclient import TestClient

from backend.app import create_app
from tests.helpers import ADMIN_EMAIL, connected_session, rows, sign_in

HUGE = [2**31, 2**63 - 1, 2**63, 10**30, 0, -1]
"""Ids and iterations no database column holds (or that no row can have)."""


def forged(settings, **claims) -> dict:
    claims.setdefault("exp", datetime.now(UTC) + timedelta(hours=1))
    token = jwt.encode(claims, settings.signing_key(), algorithm="HS256")
    return {"Authorization": f"Bearer {token}"}


def http_cases(settings, auth, device, patient_id, session_id):
    """(what, method, path, request keywords, expected status)."""
    json_device = {**device, "Content-Type": "application/json"}
    cases = []
    for big in HUGE:
        for path in (
            f"/api/patients/{big}",
            f"/api/patients/{big}/sessions",
            f"/api/patients/{big}/report.pdf",
            f"/api/patients/{big}/fhir",
            f"/api/sessions/{big}/fhir",
            f"/api/sessions/{big}",
            f"/api/sessions/{big}/iterations",
            f"/api/sessions/{big}/export.csv",
            f"/api/sessions/{big}/view",
            f"/api/sessions/{big}/replay",
        ):
            cases.append((f"id {big}", "GET", path, {"headers": auth}, 422))
        for action in ("stop", "reject", "release", "hold", "accept"):
            path = f"/api/sessions/{big}/{action}"
            cases.append(("id", "POST", path, {"headers": auth, "json": {}}, 422))
        cases.append(("id", "GET", f"/api/sessions/{big}/notes", {"headers": auth}, 422))
        cases.append(("id", "POST", f"/api/sessions/{big}/device-token", {"headers": auth}, 422))
        reach = {"iteration": 1, "score": 100.0}
        cases.append(
            (
                "device id",
                "POST",
                f"/api/sessions/{big}/reaches",
                {"json": reach, "headers": device},
                422,
            )
        )
        if big >= 1:
            body = {"iteration": big, "score": 100.0}
            path = f"/api/sessions/{session_id}/reaches"
            cases.append((f"iteration {big}", "POST", path, {"json": body, "headers": device}, 422))
    reaches = [
        '{"iteration": true, "score": 100}',
        '{"iteration": "1", "score": 100}',
        '{"iteration": 1.0, "score": 100}',
        '{"iteration": 1, "score": "120"}',
        '{"iteration": 1, "score": true}',
        '{"iteration": 1, "score": [120]}',
        '{"iteration": 1, "score": 1e400}',
        '{"iteration": 1, "score": 100, "discarded": "yes"}',
        '{"iteration": 1, "score": 100, "discarded": 1}',
        '{"iteration": 1, "end_error_cm": "1.5", "reach_time_s": 1.0}',
        '{"iteration": 1, "score": 100, "trajectory": {"t": [0, 6000], "hand": [[0,0,0],[0,0,0]]}}',
        '{"iteration": 1, "score": 100, "trajectory": {"t": [0, NaN], "hand": [[0,0,0],[0,0,0]]}}',
        '{"iteration": 1, "score": 100, "trajectory": {"t": [0], "hand": [[0,0,0]]}}',
        '{"iteration": 1, "score": 100, "trajectory": {"t": [0, 1], "hand": [[0,0],[0,0]]}}',
        '{"iteration": 1, "score": 100, "trajectory": {"t": ["0", 1], "hand": [[0,0,0],[0,0,0]]}}',
        "[]",
        "",
        "null",
        '"reach"',
        '{"iteration": 1, "score": 100}' * 2,
        "\x00",
    ]
    for body in reaches:
        path = f"/api/sessions/{session_id}/reaches"
        cases.append(
            (f"reach {body[:40]}", "POST", path, {"content": body, "headers": json_device}, 422)
        )
    text_plain = {**device, "Content-Type": "text/plain"}
    cases.append(
        (
            "reach as text",
            "POST",
            f"/api/sessions/{session_id}/reaches",
            {"content": '{"iteration": 1, "score": 1}', "headers": text_plain},
            422,
        )
    )
    unknown_session = f"/api/sessions/{session_id + 1000}/reaches"
    cases.append(
        (
            "token, unknown session",
            "POST",
            unknown_session,
            {"json": {"iteration": 1, "score": 1.0}, "headers": device},
            401,
        )
    )
    cases.append(
        (
            "next, unknown session",
            "GET",
            f"/api/sessions/{session_id + 1000}/reaches/next",
            {"headers": device},
            401,
        )
    )

    for code in [
        "P\x001",
        "P\u200d1",
        "\u0420-001",
        "P 1",
        "-P1",
        "",
        "P" * 65,
        "P/1",
        "P\n1",
        "P\u00a01",
        "\uff30\u200b",
    ]:
        cases.append(
            (
                f"code {code!r}",
                "POST",
                "/api/patients",
                {"json": {"code": code}, "headers": auth},
                422,
            )
        )
    for field, value in [
        ("display_name", "Ada\x00"),
        ("display_name", "Ada\nLovelace"),
        ("display_name", "\x1b[31mred"),
        ("notes", "left\x00side"),
        ("notes", "\x07bell"),
        ("upper_arm_cm", "30"),
        ("upper_arm_cm", [30]),
        ("side", "left\x00"),
    ]:
        body = {"code": "P-NEW", field: value}
        cases.append(
            (f"patient {field}", "POST", "/api/patients", {"json": body, "headers": auth}, 422)
        )
        patch = f"/api/patients/{patient_id}"
        cases.append(
            (f"patch {field}", "PATCH", patch, {"json": {field: value}, "headers": auth}, 422)
        )
    for body in [
        {"email": "a\x00@b.c", "display_name": "A", "password": "a long password"},
        {"email": "a@b.c", "display_name": "A\x00", "password": "a long password"},
        {"email": "a@b.c", "display_name": "A", "password": "a long\x00password"},
        {"email": "a@b.c", "display_name": "A", "password": "a long password", "role": "root"},
    ]:
        cases.append(("clinician", "POST", "/api/clinicians", {"json": body, "headers": auth}, 422))
    for form in [
        {"username": ADMIN_EMAIL + "\x00", "password": "x"},
        {"username": ADMIN_EMAIL, "password": "x\x00"},
        {"username": "\x00", "password": "\x00"},
        {"username": ADMIN_EMAIL},
        {"password": "x"},
        {"username": "a" * 300, "password": "x"},
    ]:
        cases.append(("sign-in form", "POST", "/api/auth/token", {"data": form}, 422))

    notes = f"/api/sessions/{session_id}/notes"
    for text in ["\x00", "seen\x00", "\x1b[2J", "", "n" * 5001]:
        cases.append(("note", "POST", notes, {"json": {"text": text}, "headers": auth}, 422))
    for raw in ['{"theta": NaN}', '{"theta": "1.2"}', '{"theta": 3.5}', '{"theta": true}']:
        headers = {**auth, "Content-Type": "application/json"}
        for action in ("hold", "accept"):
            path = f"/api/sessions/{session_id}/{action}"
            cases.append(
                (f"{action} {raw}", "POST", path, {"content": raw, "headers": headers}, 422)
            )
    new_session = f"/api/patients/{patient_id}/sessions"
    nine = ", ".join(["0.5"] * 9)
    settings_of = {
        "bayes-quadratic": [
            '{"sigma_0": Infinity}',
            '{"sigma_0": NaN}',
            '{"sigma_0": 1e400}',
            '{"sigma_0": 1e200}',
            '{"sigma_0": "18"}',
            '{"sigma_0": {"x": 1}}',
            f'{{"lag_pole": [{nine}], "lag_feedthrough": [{nine}]}}',
            '{"lag_length": 1000000}',
            '{"samples": 1000000}',
            '{"sig\\u0000ma_0": 1}',
        ],
        "bo": [
            '{"grid_step": 1e-5}',
            '{"grid_step": 0.001}',
            '{"grid_step": 1e-320}',
            '{"signal_std": 1e200}',
        ],
        "bo\\u0000": ["{}"],
    }
    bodies = [
        f'{{"task": "connected", "personalizer": "{name}", "personalizer_settings": {values}}}'
        for name, settings_list in settings_of.items()
        for values in settings_list
    ] + [
        '{"task": "connected", "iterations": 1000000000}',
        '{"task": "connected", "iterations": true}',
        '{"task": "simulated", "seed": 9223372036854775808}',
        '{"task": "simulated", "seed": -1}',
        '{"task": "simulated", "start_theta": NaN}',
        '{"task": "simulated", "speed": 0}',
        '{"task": "connected\\u0000"}',
    ]
    for raw in bodies:
        headers = {**auth, "Content-Type": "application/json"}
        cases.append(
            (
                f"session {raw[12:70]}",
                "POST",
                new_session,
                {"content": raw, "headers": headers},
                422,
            )
        )

    for claims in [
        {},
        {"sub": "abc"},
        {"sub": 1},
        {"sub": "99999999999999999999"},
        {"sub": "-1"},
        {"sub": "1.5"},
        {"sub": "0"},
        {"sub": "\u0661"},
        {"sub": None},
    ]:
        cases.append(
            (f"jwt {claims}", "GET", "/api/patients", {"headers": forged(settings, **claims)}, 401)
        )
    unsigned = jwt.encode({"sub": "1"}, None, algorithm="none")
    for bearer in [unsigned, "x", "a.b.c", "Bearer", "\u00e9", "\x00"]:
        cases.append(
            (
                "jwt junk",
                "GET",
                "/api/patients",
                {"headers": {"Authorization": f"Bearer {bearer}".encode()}},
                401,
            )
        )
    return cases


def test_hostile_requests_get_a_clean_4xx_and_change_nothing(any_database):
    with TestClient(create_app(any_database)) as client:
        auth = sign_in(client)
        patient = client.post("/api/patients", json={"code": "P-001"}, headers=auth).json()
        session_id, device = connected_session(client, auth, patient)
        cases = http_cases(any_database, auth, device, patient["id"], session_id)
        before = rows(any_database.database_url)
        wrong = []
        for what, method, path, request, expected in cases:
            answer = client.request(method, path, **request)
            if answer.status_code != expected or "detail" not in answer.json():
                wrong.append((what, method, path, answer.status_code, answer.text[:200]))
        assert wrong == [], "\n".join(map(repr, wrong))
        assert rows(any_database.database_url) == before
    assert len(cases) >= 200
    print(f"hostile input: {len(cases)} requests, each its documented 4xx, nothing changed")

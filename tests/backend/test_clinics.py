"""Clinics kept apart through the API, on SQLite and PostgreSQL: another clinic's
patient, session or export is a 404 exactly like one that does not exist, and asking
changes nothing."""

import argparse

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

import storage
from backend import clinic
from backend.app import create_app
from backend.contracts import CloseCode
from tests.helpers import connected_session, rows, sign_in

SOUTH_ADMIN, SOUTH_PASSWORD = "admin@south.example", "south password"


def add_clinic(settings, monkeypatch, name: str, email: str) -> None:
    """What a deployment runs: `synergyfit clinic add NAME --admin-email EMAIL`."""
    parser = argparse.ArgumentParser()
    clinic.add_arguments(parser)
    monkeypatch.setenv("SYNERGYFIT_ADMIN_PASSWORD", SOUTH_PASSWORD)
    args = parser.parse_args(
        ["add", name, "--admin-email", email, "--database-url", settings.database_url]
    )
    assert args.handler(args) == 0


def test_each_clinic_is_told_its_own_name(client, settings, monkeypatch):
    add_clinic(settings, monkeypatch, "South clinic", SOUTH_ADMIN)
    south = sign_in(client, SOUTH_ADMIN, SOUTH_PASSWORD)
    assert client.get("/api/clinic", headers=south).json()["name"] == "South clinic"
    assert client.get("/api/clinic", headers=sign_in(client)).json()["name"] != "South clinic"


def test_a_clinician_sees_only_their_clinics_patients(any_database, monkeypatch):
    with TestClient(create_app(any_database)) as client:
        north = sign_in(client)
        patient = client.post("/api/patients", json={"code": "P-001"}, headers=north).json()
        session_id, device = connected_session(client, north, patient)
        client.post(
            f"/api/sessions/{session_id}/reaches",
            json={"iteration": 1, "score": 99.0},
            headers=device,
        )
        north_clinician = client.get("/api/auth/me", headers=north).json()
        add_clinic(any_database, monkeypatch, "South clinic", SOUTH_ADMIN)
        south = sign_in(client, SOUTH_ADMIN, SOUTH_PASSWORD)

        before = rows(any_database.database_url)
        p, s = patient["id"], session_id
        hidden = [
            ("GET", f"/api/patients/{p}"),
            ("PATCH", f"/api/patients/{p}"),
            ("POST", f"/api/patients/{p}/archive"),
            ("POST", f"/api/patients/{p}/restore"),
            ("GET", f"/api/patients/{p}/sessions"),
            ("POST", f"/api/patients/{p}/sessions"),
            ("GET", f"/api/patients/{p}/report.pdf"),
            ("GET", f"/api/patients/{p}/fhir"),
            ("GET", f"/api/sessions/{s}/fhir"),
            ("GET", f"/api/sessions/{s}"),
            ("GET", f"/api/sessions/{s}/iterations"),
            ("GET", f"/api/sessions/{s}/export.csv"),
            ("GET", f"/api/sessions/{s}/export.json"),
            ("GET", f"/api/sessions/{s}/report.pdf"),
            ("GET", f"/api/sessions/{s}/view"),
            ("POST", f"/api/sessions/{s}/replay-link"),
            ("POST", f"/api/sessions/{s}/pause"),
            ("POST", f"/api/sessions/{s}/stop"),
            ("POST", f"/api/sessions/{s}/device-token"),
            ("POST", f"/api/sessions/{s}/hold"),
            ("POST", f"/api/sessions/{s}/release"),
            ("POST", f"/api/sessions/{s}/accept"),
            ("POST", f"/api/sessions/{s}/reject"),
            ("POST", f"/api/sessions/{s}/notes"),
            ("GET", f"/api/sessions/{s}/notes"),
            ("POST", f"/api/sessions/{s}/archive"),
            ("POST", f"/api/sessions/{s}/restore"),
            ("PATCH", f"/api/clinicians/{north_clinician['id']}"),
            ("POST", f"/api/clinicians/{north_clinician['id']}/password"),
        ]
        answers = []
        for method, path in hidden:
            body = {
                "sessions": {"task": "connected"},
                "notes": {"text": "seen"},
                "password": {"password": "a long password"},
            }.get(path.rsplit("/", 1)[1], {})
            answers.append(
                client.request(
                    method, path, headers=south, **({"json": body} if method != "GET" else {})
                ).status_code
            )
        assert answers == [404] * len(hidden)
        missing = client.get("/api/sessions/999999", headers=south).json()["detail"]
        assert client.get(f"/api/sessions/{s}", headers=south).json()["detail"] == missing.replace(
            "999999", str(s)
        )
        with client.websocket_connect(f"/api/sessions/{s}/events", headers=south) as ws:
            assert ws.receive_json()["status"] == 404
            with pytest.raises(WebSocketDisconnect) as closed:
                ws.receive_json()
        assert closed.value.code == CloseCode.not_found
        assert client.get("/api/patients", headers=south).json() == []
        assert client.get("/api/patients?include_archived=true", headers=south).json() == []
        assert rows(any_database.database_url) == before

        theirs = client.post("/api/patients", json={"code": "P-001"}, headers=south)
        assert theirs.status_code == 201  # codes are unique within a clinic only
        body = {
            "email": "dr@south.example",
            "display_name": "Dr South",
            "password": "a long password",
        }
        colleague = client.post("/api/clinicians", json=body, headers=south).json()
        assert (
            colleague["clinic_id"] == client.get("/api/auth/me", headers=south).json()["clinic_id"]
        )
        assert colleague["clinic_id"] != north_clinician["clinic_id"]
        assert [x["id"] for x in client.get("/api/patients", headers=north).json()] == [p]
        assert client.get(f"/api/sessions/{s}/iterations", headers=north).json()[0]["score"] == 99.0


def test_an_email_of_another_clinic_is_a_fresh_email_to_this_one(any_database, monkeypatch):
    """An admin learns nothing of another clinic's accounts: creating its email is answered
    as a fresh email is, the new account is this clinic's own, and the other's stays out of
    sight; both sign in, and a sign-in that fits both names the clinic."""
    shared, fresh = "ada@example.org", "new@example.org"
    with TestClient(create_app(any_database)) as client:
        north = sign_in(client)
        add_clinic(any_database, monkeypatch, "South clinic", SOUTH_ADMIN)
        south = sign_in(client, SOUTH_ADMIN, SOUTH_PASSWORD)

        def create(headers: dict, email: str, password: str) -> tuple[int, dict]:
            body = {"email": email, "display_name": "Dr Ada", "password": password}
            answer = client.post("/api/clinicians", json=body, headers=headers)
            return answer.status_code, answer.json()

        status, south_ada = create(south, shared, "south's password")
        assert status == 201
        answers = [create(north, email, "north's password") for email in (shared, fresh)]
        assert [status for status, _ in answers] == [201, 201]
        (_, north_ada), (_, new) = answers
        same_shape = {k: v for k, v in north_ada.items() if k not in ("id", "email", "created_at")}
        assert same_shape == {
            k: v for k, v in new.items() if k not in ("id", "email", "created_at")
        }
        assert north_ada["clinic_id"] != south_ada["clinic_id"]
        listed = client.get("/api/clinicians", headers=north).json()
        assert [c["id"] for c in listed if c["email"] == shared] == [north_ada["id"]]
        for method, path, body in [
            ("PATCH", f"/api/clinicians/{south_ada['id']}", {"active": False}),
            ("POST", f"/api/clinicians/{south_ada['id']}/password", {"password": "taken over!"}),
        ]:
            hidden = client.request(method, path, json=body, headers=north)
            missing = client.request(
                method, path.replace(str(south_ada["id"]), "999999"), json=body, headers=north
            )
            assert hidden.status_code == missing.status_code == 404
        audit = client.get("/api/audit", headers=north).json()
        assert south_ada["id"] not in [
            e["detail"].get("clinician_id") for e in audit if e["detail"]
        ]

        # the same clinic: the taken email and a look-alike of it
        assert create(north, shared, "another password")[1]["code"] == "already-exists"
        dotted = create(north, "ada\u0307@example.org", "another password")
        assert dotted[0] == 409 and dotted[1]["code"] == "already-exists"

        def me(email: str, password: str, **clinic) -> dict:
            form = {"username": email, "password": password, **clinic}
            answer = client.post("/api/auth/token", data=form)
            assert answer.status_code == 200, answer.text
            token = {"Authorization": f"Bearer {answer.json()['access_token']}"}
            return client.get("/api/auth/me", headers=token).json() | {"token": token}

        assert me(shared, "north's password")["id"] == north_ada["id"]
        assert me(shared, "south's password")["id"] == south_ada["id"]
        wrong = client.post("/api/auth/token", data={"username": shared, "password": "wrong!"})
        nobody = client.post("/api/auth/token", data={"username": "no@x.org", "password": "wrong!"})
        assert wrong.status_code == nobody.status_code == 401
        assert wrong.json() == nobody.json()

        # one person, one password in both clinics: the sign-in names the clinic
        reset = {"password": "south's password"}
        path = f"/api/clinicians/{north_ada['id']}/password"
        assert client.post(path, json=reset, headers=north).status_code == 204
        both = client.post("/api/auth/token", data={"username": shared, **reset})
        assert both.status_code == 409 and both.json()["code"] == "clinic-needed"
        choices = {c["id"]: c["name"] for c in both.json()["clinics"]}
        assert set(choices) == {north_ada["clinic_id"], south_ada["clinic_id"]}
        assert choices[south_ada["clinic_id"]] == "South clinic"
        in_north = me(shared, reset["password"], clinic_id=north_ada["clinic_id"])
        in_south = me(shared, reset["password"], clinic_id=south_ada["clinic_id"])
        assert (in_north["id"], in_south["id"]) == (north_ada["id"], south_ada["id"])
        elsewhere = {"username": shared, **reset, "clinic_id": 999999}
        assert client.post("/api/auth/token", data=elsewhere).json() == nobody.json()

        # a reset, a sign-out and a deactivation each end one account's sign-ins only
        assert client.post("/api/auth/sign-out", headers=in_north["token"]).status_code == 204
        assert client.get("/api/auth/me", headers=in_south["token"]).status_code == 200
        change = {"active": False}
        client.patch(f"/api/clinicians/{north_ada['id']}", json=change, headers=north)
        assert client.get("/api/auth/me", headers=in_south["token"]).status_code == 200
        assert me(shared, reset["password"])["id"] == south_ada["id"]
        path = f"/api/clinicians/{south_ada['id']}/password"
        assert (
            client.post(path, json={"password": "south's next one"}, headers=south).status_code
            == 204
        )
        assert client.get("/api/auth/me", headers=in_south["token"]).status_code == 401
        client.patch(f"/api/clinicians/{north_ada['id']}", json={"active": True}, headers=north)
        assert me(shared, reset["password"])["id"] == north_ada["id"]


def test_signing_in_to_ones_own_account_buys_no_guesses_at_another_clinics(
    client, settings, monkeypatch
):
    """The admin who sets this clinic's account's password can sign in to it whenever they
    like: between guesses at the password of another clinic's account with the same email,
    that buys no fresh attempts, from a known browser or a stranger's."""
    add_clinic(settings, monkeypatch, "South clinic", SOUTH_ADMIN)
    shared = "ada@example.org"
    for admin, password in (
        (sign_in(client, SOUTH_ADMIN, SOUTH_PASSWORD), "south's secret"),
        (sign_in(client), "north's password"),
    ):
        body = {"email": shared, "display_name": "Dr Ada", "password": password}
        assert client.post("/api/clinicians", json=body, headers=admin).status_code == 201
    own = {"username": shared, "password": "north's password"}
    for browser in ("known", "stranger"):
        client.cookies.clear()
        assert client.post("/api/auth/token", data=own).status_code == 200
        answers = []
        for guess in range(settings.sign_in_attempts + 1):
            if browser == "stranger":
                client.cookies.clear()
            form = {"username": shared, "password": f"guess {browser} {guess}"}
            answers.append(client.post("/api/auth/token", data=form).status_code)
            assert client.post("/api/auth/token", data=own).status_code == (
                200 if guess < settings.sign_in_attempts - 1 else 429
            )
        assert answers == [401] * settings.sign_in_attempts + [429]
        south = {"username": shared, "password": "south's secret"}
        assert client.post("/api/auth/token", data=south).status_code == 429


def test_a_clinic_is_not_added_with_an_admin_email_the_dashboard_refuses(settings, monkeypatch):
    """The command checks the first admin's email as the dashboard's form does: a
    mixed-script look-alike is refused and nothing is made; an address is kept normalised."""
    before = rows(settings.database_url)
    parser = argparse.ArgumentParser()
    clinic.add_arguments(parser)
    monkeypatch.setenv("SYNERGYFIT_ADMIN_PASSWORD", SOUTH_PASSWORD)
    for email, answer in (("\u0430dmin@south.example", 2), ("Admin@South.Example", 0)):
        add = ["add", "South", "--admin-email", email, "--database-url", settings.database_url]
        args = parser.parse_args(add)
        assert args.handler(args) == answer
        if answer:
            assert rows(settings.database_url) == before
    engine = storage.make_engine(settings.database_url)
    try:
        with storage.make_sessionmaker(engine)() as db:
            south = storage.get_clinic(db, 2)
            admin = storage.get_clinician_by_email(db, "admin@south.example", clinic_id=south.id)
            assert (south.name, admin.role) == ("South", storage.Role.admin)
    finally:
        engine.dispose()

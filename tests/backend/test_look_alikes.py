"""Look-alike identities are one identity: emails normalised and compared by what they look
like, mixed-script look-alikes refused; patient codes whatever their case; names without
invisible or direction-changing characters."""

import pytest

ORIGINAL = "anna@klinik.example"
LOOK_ALIKES = [
    "\u0430nna@klinik.example",  # Cyrillic а
    "anna@klinik.\u0435xample",  # Cyrillic е in the domain
    "anna@\uff4blinik.example",  # full-width ｋ
    "an\u200bna@klinik.example",  # zero-width space
    "an\u200dna@klinik.example",  # zero-width joiner
    "anna\u202e@klinik.example",  # right-to-left override
    "an\u00adna@klinik.example",  # soft hyphen
    "anna\u0307@klinik.example",  # combining dot
    "Anna@Klinik.Example",
]


def clinician(email: str, name: str = "Anna") -> dict:
    return {"email": email, "password": "a long enough password", "display_name": name}


def test_look_alikes_of_an_email_make_no_second_account(client, auth):
    assert client.post("/api/clinicians", json=clinician(ORIGINAL), headers=auth).status_code == 201
    answers = [client.post("/api/clinicians", json=clinician(e), headers=auth) for e in LOOK_ALIKES]
    assert [a.status_code for a in answers if a.status_code not in (409, 422)] == []
    emails = [c["email"] for c in client.get("/api/clinicians", headers=auth).json()]
    assert emails.count(ORIGINAL) == 1 and len(emails) == 2  # the admin and Anna


@pytest.mark.parametrize(
    ("name", "kept"),
    [("An\u200bna Mül\u00adler", "Anna Müller"), ("A\u202eB", "AB"), ("Dr. 李", "Dr. 李")],
)
def test_names_lose_invisible_characters(client, auth, name, kept):
    answer = client.post("/api/patients", json={"code": "N-1", "display_name": name}, headers=auth)
    assert answer.status_code == 201 and answer.json()["display_name"] == kept


def test_a_name_mixing_look_alike_scripts_in_a_word_is_refused(client, auth):
    body = clinician("boris@klinik.example", "\u0412oris")  # Cyrillic В
    assert client.post("/api/clinicians", json=body, headers=auth).status_code == 422


def test_patient_codes_are_one_whatever_their_case(client, auth):
    assert client.post("/api/patients", json={"code": "LA-144147"}, headers=auth).status_code == 201
    again = client.post("/api/patients", json={"code": "la-144147"}, headers=auth)
    assert again.status_code == 409 and again.json()["code"] == "already-exists"


def test_an_address_signs_in_as_typed_whatever_its_normal_form(client, auth, settings):
    """ "Straße@Klinik.example" is kept as "strasse@klinik.example"; its clinician signs in
    typing either, and the sign-in limit counts both ways of typing it as one address."""
    made = client.post("/api/clinicians", json=clinician("Straße@Klinik.example"), headers=auth)
    assert made.status_code == 201 and made.json()["email"] == "strasse@klinik.example"
    password = clinician("")["password"]
    for typed in ("Straße@Klinik.example", "strasse@klinik.example", "STRASSE@klinik.example"):
        form = {"username": typed, "password": password}
        assert client.post("/api/auth/token", data=form).status_code == 200, typed
    client.cookies.clear()  # a stranger's browser
    typings = ["Straße@Klinik.example", "strasse@klinik.example"] * settings.sign_in_attempts
    answers = [
        client.post("/api/auth/token", data={"username": typed, "password": "wrong one"})
        for typed in typings[: settings.sign_in_attempts + 1]
    ]
    assert [a.status_code for a in answers] == [401] * settings.sign_in_attempts + [429]

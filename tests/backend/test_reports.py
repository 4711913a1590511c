"""Reports and exports: PDFs read back with poppler, CSV/JSON round trips, audit."""

import csv
import io
import subprocess
from datetime import UTC, datetime
from zoneinfo import ZoneInfo

import numpy as np
import pytest
from sqlalchemy import text as sql

import personalizer
import storage
from backend import cli
from backend.live import task_sources
from backend.views.reports import data, export
from personalizer import GreyBoxPatient, base, one_session, task
from storage import ENDED_STATES, TaskKind, trajectories
from tests.helpers import (
    ADMIN_PASSWORD,
    POPPLER,
    SIMULATED,
    connected_session,
    create_session,
    pdf_text,
    require,
    session_in,
)

SIGNED = {"password": ADMIN_PASSWORD, "override_reason": "60 reaches were enough here"}
"""A signed acceptance, overriding a verdict that did not converge."""


def flat(words: str) -> str:
    """Text with its layout's runs of white space folded, for phrases that span table cells."""
    return " ".join(words.split())


def render_pages(pdf: bytes, folder) -> tuple[int, list]:
    """(pages pdfinfo counts, the PNG files pdftoppm rendered)."""
    folder.mkdir()
    path = folder / "report.pdf"
    path.write_bytes(pdf)
    info = subprocess.run(
        [require("pdfinfo", POPPLER), str(path)], check=True, capture_output=True, text=True
    ).stdout
    pages = int(next(line for line in info.splitlines() if line.startswith("Pages:")).split()[1])
    subprocess.run(
        [require("pdftoppm", POPPLER), "-png", "-r", "40", str(path), str(folder / "page")],
        check=True,
    )
    return pages, sorted(folder.glob("page*.png"))


@pytest.fixture
def finished(client, auth, patient) -> dict:
    """A simulated session of 60 reaches of subject A, run to its finish."""
    session_id = create_session(client, auth, patient, SIMULATED)
    assert client.post(f"/api/sessions/{session_id}/start", headers=auth).status_code == 200
    session = session_in(client, auth, session_id, *ENDED_STATES)
    assert session["state"] == "finished", session
    return session


@pytest.fixture
def accepted(client, auth, finished) -> dict:
    """`finished`, its result accepted by the admin, with a clinician's note."""
    note = {"text": "Patient tired after reach 40."}
    assert client.post(f"/api/sessions/{finished['id']}/notes", json=note, headers=auth).is_success
    response = client.post(f"/api/sessions/{finished['id']}/accept", json=SIGNED, headers=auth)
    assert response.status_code == 200, response.text
    return response.json()


@pytest.fixture
def with_discards(client, auth, patient) -> dict:
    """A connected session of 12 scored reaches; reaches 3, 7 and 8 took over 3 s."""
    session_id = create_session(client, auth, patient, {"task": "connected", "iterations": 12})
    client.post(f"/api/sessions/{session_id}/start", headers=auth)
    token = client.post(f"/api/sessions/{session_id}/device-token", headers=auth).json()["token"]
    device = {"Authorization": f"Bearer {token}"}
    index, scored = 1, 0
    while scored < 12:
        slow = index in (3, 7, 8)
        reach = {
            "iteration": index,
            "end_error_cm": 0.5 + 0.1 * (index % 5),
            "reach_time_s": 3.4 if slow else 0.9 + 0.05 * (index % 4),
        }
        response = client.post(f"/api/sessions/{session_id}/reaches", json=reach, headers=device)
        assert response.status_code == 200, response.text
        index, scored = index + 1, scored + (not slow)
    return client.get(f"/api/sessions/{session_id}", headers=auth).json()


def exports(session_id: int) -> list[str]:
    return [
        f"/api/sessions/{session_id}/{name}" for name in ("export.csv", "export.json", "report.pdf")
    ]


def same(exported, stored) -> None:
    """Equal, and floats bit for bit (float.hex tells 0.1 + 2e-17 from 0.1)."""
    if isinstance(stored, float):
        assert isinstance(exported, float) and exported.hex() == stored.hex()
    else:
        assert exported == stored


def test_session_pdf_states_the_result_awaiting_a_decision_then_accepted(
    client, auth, finished, tmp_path
):
    response = client.get(f"/api/sessions/{finished['id']}/report.pdf", headers=auth)
    assert response.status_code == 200 and response.headers["content-type"] == "application/pdf"
    words = pdf_text(response.content, tmp_path)
    assert "P-001" in words
    theta = finished["result"]["theta"]
    assert f"Recommended θ = {theta:.3f}: awaiting a clinician's decision" in words
    assert "60 scored" in words and "Personalized θ =" not in words
    assert "simulated person (study participant A, seed 1" in flat(words)  # as the dashboard
    assert "the planned reaches were done" in words
    assert "What to do" in words  # advice while it awaits the decision
    client.post(f"/api/sessions/{finished['id']}/notes", json={"text": "Good day."}, headers=auth)
    client.post(f"/api/sessions/{finished['id']}/accept", json=SIGNED, headers=auth)
    response = client.get(f"/api/sessions/{finished['id']}/report.pdf", headers=auth)
    words = pdf_text(response.content, tmp_path)
    assert f"Personalized θ = {theta:.3f}, accepted by Administrator" in words
    assert "Good day." in words and "Decision" in words
    signed = f"“accepted θ = {theta:.3f} as the patient's personalized θ”"
    assert "confirmed with their password" in words and signed in flat(words)
    assert "Fitted preference map" in words and "delta method" in words
    # the map's θ* is a second reading, and the appendix says so beside the first page's θ
    assert f"The result on the first page (θ {theta:.3f}) is the method's own" in flat(words)
    pages, pngs = render_pages(response.content, tmp_path / "pages")
    assert pages >= 3 and len(pngs) == pages

    # the first page is the clinician's; the technical detail is the appendix's
    first = flat(pdf_text(response.content, tmp_path, pages=(1, 1)))
    assert f"Personalized θ = {theta:.3f}" in first and "What to do" not in first  # decided
    assert "Best θ of the fitted curve" not in first  # one best θ on the clinician's page
    assert "Good day." in first and "Reviewed by" in first and "Signature" in first
    for jargon in ("dither_amplitude", "omega_o", "delta method", "σ̂²", "Coefficients λ0"):
        assert jargon not in first, jargon
    appendix = flat(pdf_text(response.content, tmp_path, pages=(pages - 1, pages)))
    assert "Appendix: technical detail" in appendix and "dither_amplitude" in appendix


def test_patient_pdf_lists_sessions_and_the_latest_summary(
    client, auth, patient, with_discards, tmp_path
):
    path = f"/api/sessions/{with_discards['id']}/accept"
    accepted = client.post(path, json=SIGNED, headers=auth).json()
    practice = create_session(client, auth, patient, SIMULATED)  # created, never run
    response = client.get(f"/api/patients/{patient['id']}/report.pdf", headers=auth)
    assert response.status_code == 200
    words = flat(pdf_text(response.content, tmp_path))
    assert "Patient report — P-001" in words
    theta = accepted["personalized_theta"]
    assert f"Personalized θ now {theta:.3f}, accepted from session #{accepted['id']}" in words
    assert f"Latest session: #{accepted['id']}" in words
    assert "1 (1 finished); 1 practice (simulated)" in words
    assert f"Personalized θ = {theta:.3f}, accepted by Administrator" in words  # page 2 agrees
    clinical, apart = words.split("Practice sessions (simulated, not the patient)")
    assert "12 scored, 3 repeated" in clinical and "0 so far" not in clinical
    assert f" {practice} " in apart and "0 so far" in apart
    # task and method in words, not their codes (a cell's words wrap over its lines)
    assert "simulated person;" in apart and "simulated," not in apart
    assert "bayes-quadratic" not in apart and "connected," not in clinical
    pages, pngs = render_pages(response.content, tmp_path / "pages")
    assert len(pngs) == pages >= 1


def test_csv_is_one_row_a_reach_in_clinical_words_rounded_to_its_precision(
    client, auth, finished, db
):
    response = client.get(f"/api/sessions/{finished['id']}/export.csv", headers=auth)
    assert response.headers["content-type"].startswith("text/csv")
    header = response.text.splitlines()[0]
    assert header.split(",")[:5] == [
        "Patient code",
        "Session",
        "Reach",
        "Theta used",
        "Best theta so far",
    ]
    assert "theta_hat" not in header and "curvature" not in header and "mode" not in header
    rows = list(csv.DictReader(io.StringIO(response.text)))
    stored = storage.list_iterations(db, finished["id"])
    assert len(rows) == len(stored) == 60
    nested = {"personalizer_state", "task_state", "trajectory", "lsl_clock"}  # in the JSON only
    scalars = set(export.columns(stored[0])) - nested - {"id"}
    assert {c.field for c in export.CSV_COLUMNS} == scalars | {"patient_code", "failure_reason"}
    assert {r["Patient code"] for r in rows} == {"P-001"}
    assert max(len(cell) for row in rows for cell in row.values()) < 40  # no blobs
    assert set(export.MODE_WORDS) == set(personalizer.MODES)
    for row, original in zip(rows, stored, strict=True):
        assert int(row["Reach"]) == original.index
        assert row["Theta used"] == f"{original.theta:.3f}"
        assert row["Best theta so far"] == f"{original.theta_hat:.3f}"
        assert row["Score"] == ("" if original.score is None else f"{original.score:.2f}")
        assert row["Failed"] == ("yes" if original.discarded else "no")
        assert row["What the method did"] == export.MODE_WORDS[original.mode]
        assert len(row["Recorded at (UTC)"]) == len("2026-12-20 17:35:53")
        for column in export.CSV_COLUMNS:  # a float never longer than its precision
            if column.digits is not None and row[column.header]:
                assert len(row[column.header].partition(".")[2]) == column.digits
    assert any(r["What the method did"] == "Exploring" for r in rows)


def test_json_round_trips_and_is_enough_to_rerun_the_simulated_session(client, auth, accepted, db):
    finished = accepted
    url = f"/api/sessions/{finished['id']}/export.json?trajectories=true"
    document = client.get(url, headers=auth).json()
    stored = storage.list_iterations(db, finished["id"])
    for row, original in zip(document["iterations"], stored, strict=True):
        assert row.keys() == export.columns(original).keys()
        for name, value in export.columns(original).items():
            value = value.isoformat() if isinstance(value, datetime) else value
            same(row[name], value)
    session = document["session"]
    assert "device_token_hash" not in session
    assert document["patient"] == {"id": finished["patient_id"], "code": "P-001"}
    assert document["personalized_synergy"]["theta"] == finished["personalized_theta"]
    assert document["result"]["theta"] == finished["result"]["theta"]
    assert [n["text"] for n in document["notes"]] == ["Patient tired after reach 40."]

    # Re-run: the personalizer from its kind, settings and the session's range, the patient
    # from subject + seed.
    algorithm, _ = personalizer.TUNINGS[session["tuning"]]
    safe = task.SafeRange(session["theta_min"], session["theta_max"], session["max_step"])
    settings = algorithm.settings_type(
        **{
            k: tuple(v) if isinstance(v, list) else v
            for k, v in session["personalizer_settings"].items()
        },
        **base.range_settings(algorithm.settings_type, safe),
    )
    # as the live path steps it: one session's update (scalar where the algorithm has one)
    p = one_session.SCALAR.get(algorithm.kind, algorithm).from_state(algorithm(settings).state)
    patient = GreyBoxPatient.from_state(
        task_sources.initial_task_state(
            TaskKind(session["task_kind"]), session["subject"], session["seed"]
        )
    )
    for row in document["iterations"]:
        theta = task.clamp_theta(p.theta)
        score = min(max(patient.reach(theta), 0.0), 200.02)
        p.update(score)
        assert (row["theta"], row["score"], row["theta_hat"]) == (theta, score, p.theta_hat)
    assert len(document["iterations"]) == session["planned_iterations"]


def arm_over(reach: int, samples: int = 500) -> dict:
    t = [k / 90 for k in range(samples)]
    return {
        "t": t,
        "hand": [[0.3 - x / 9, 1.1 + reach / 100, 0.2 + x / 3] for x in t],
        "shoulder": [0.1 + x / 4 for x in t],
        "elbow": [1.7 - x / 5 for x in t],
    }


def test_the_json_export_carries_trajectories_only_when_asked(client, auth, patient):
    session_id, device = connected_session(client, auth, patient)
    sent = [arm_over(reach) for reach in (1, 2, 3)]
    for index, trajectory in enumerate(sent, start=1):
        reach = {"iteration": index, "score": 100.0 + index, "trajectory": trajectory}
        url = f"/api/sessions/{session_id}/reaches"
        assert client.post(url, json=reach, headers=device).status_code == 200
    url = f"/api/sessions/{session_id}/export.json"
    plain = client.get(url, headers=auth)
    full = client.get(f"{url}?trajectories=true", headers=auth)
    assert plain.status_code == full.status_code == 200
    assert plain.headers["content-disposition"] == full.headers["content-disposition"]
    assert plain.json()["trajectories"] is False and full.json()["trajectories"] is True
    assert [r["score"] for r in plain.json()["iterations"]] == [101.0, 102.0, 103.0]
    assert not any("trajectory" in r for r in plain.json()["iterations"])
    for row, trajectory in zip(full.json()["iterations"], sent, strict=True):
        assert row["trajectory"].keys() == trajectory.keys()
        for name, values in trajectory.items():
            assert abs(np.asarray(row["trajectory"][name]) - np.asarray(values)).max() <= 5e-7
    # three reaches' trajectories outweigh the rest of the export several times (the rest
    # holds the final personalizer state: the default's two filters, about 5 kB of its 9 kB)
    assert len(plain.content) * 5 < len(full.content)
    with client.app.state.open_db() as db:
        stored = db.execute(sql("SELECT trajectory FROM iterations")).scalars().all()
    assert [bytes(b[:2]) for b in stored] == [trajectories.PACKED] * 3  # packed, not JSON
    assert client.get(f"{url}?trajectories=maybe", headers=auth).status_code == 422


def test_the_json_export_is_written_as_its_iterations_are_read(finished, db):
    """The session first, then each iteration as its page is read: what is held at once is
    one page."""
    report = data.session_report(db, finished["id"], data.Provenance("North", "a test"))
    read = []

    def pages():
        for page in storage.iteration_pages(db, finished["id"], size=25):
            read.append(len(page))
            yield page

    pieces = export.session_json(report, pages())
    assert '"iterations": [' in next(pieces) and read == []
    assert next(pieces).count('"index"') == 1 and read == [25]  # a row at a time
    for _ in range(25):
        next(pieces)
    assert read == [25, 25]
    rest = list(pieces)
    assert read == [25, 25, 10] and len(rest) == 60 - 26 + 1  # the rows left, the end


def test_discarded_reaches_are_exported_and_listed_in_the_report(
    client, auth, with_discards, db, tmp_path
):
    session_id = with_discards["id"]
    assert with_discards["state"] == "finished"
    rows = list(
        csv.DictReader(
            io.StringIO(client.get(f"/api/sessions/{session_id}/export.csv", headers=auth).text)
        )
    )
    assert [int(r["Reach"]) for r in rows if r["Failed"] == "yes"] == [3, 7, 8]
    assert all(r["Score"] == "" for r in rows if r["Failed"] == "yes")
    reasons = [r["Why it failed"] for r in rows if r["Failed"] == "yes"]
    assert reasons == ["too slow by 0.40 s (3.40 s, the limit is 3 s)"] * 3  # the PDF's words
    assert all(r["Why it failed"] == "" for r in rows if r["Failed"] == "no")
    document = client.get(f"/api/sessions/{session_id}/export.json", headers=auth).json()
    assert [r["index"] for r in document["iterations"] if r["discarded"]] == [3, 7, 8]
    assert len(document["iterations"]) == len(storage.list_iterations(db, session_id)) == 15
    pdf = client.get(f"/api/sessions/{session_id}/report.pdf", headers=auth)
    assert pdf.status_code == 200
    words = pdf_text(pdf.content, tmp_path)
    assert "12 scored, 3 repeated" in words
    assert "3 reaches failed" in words
    discarded_table = words[words.index("Failed reaches") :]
    assert all(f" {i} " in discarded_table for i in (3, 7, 8)) and "3.40" in discarded_table
    assert flat(discarded_table).count("too slow by 0.40 s (3.40 s, the limit is 3 s)") == 3


def test_a_session_with_no_iteration_exports_and_reports(client, auth, patient, tmp_path):
    session_id = create_session(client, auth, patient, SIMULATED)
    csv_text, json_doc, pdf = (client.get(url, headers=auth) for url in exports(session_id))
    assert csv_text.status_code == json_doc.status_code == pdf.status_code == 200
    assert csv_text.text == ",".join(c.header for c in export.CSV_COLUMNS) + "\n"
    assert json_doc.json()["iterations"] == [] and json_doc.json()["personalized_synergy"] is None
    assert "No reach was recorded" in pdf_text(pdf.content, tmp_path)
    patient_pdf = client.get(f"/api/patients/{patient['id']}/report.pdf", headers=auth)
    assert patient_pdf.status_code == 200


def test_the_longest_notes_flow_over_pages_with_their_line_breaks(client, auth, patient, tmp_path):
    """Found by the fuzzer: a note taller than a page was a 500 (a table row cannot break)."""
    session_id = create_session(client, auth, patient, SIMULATED)
    longest = "\n".join(f"line {i} of a long note" for i in range(250))[:5000]
    for text in (longest, "x" * 5000, "first line\nsecond line"):
        note = client.post(f"/api/sessions/{session_id}/notes", json={"text": text}, headers=auth)
        assert note.status_code == 201, note.text
    for url in (f"/api/sessions/{session_id}/report.pdf", f"/api/patients/{patient['id']}/fhir"):
        assert client.get(url, headers=auth).status_code == 200, url
    pdf = client.get(f"/api/sessions/{session_id}/report.pdf", headers=auth).content
    words = pdf_text(pdf, tmp_path)
    assert "line 0 of a long note" in words and "line 200 of a long note" in words
    assert "first line\n" in words and "second line" in words


def test_exports_refuse_anonymous_requests_and_audit_signed_in_ones(
    client, auth, patient, finished, db
):
    urls = [*exports(finished["id"]), f"/api/patients/{patient['id']}/report.pdf"]
    before = len(storage.audit_log(db))
    for url in urls:
        assert client.get(url).status_code == 401
        assert client.get(url, headers={"Authorization": "Bearer nonsense"}).status_code == 401
    assert len(storage.audit_log(db)) == before
    for url in urls:
        assert client.get(url, headers=auth).status_code == 200
    entries = [e for e in storage.audit_log(db) if e.action == "export"]
    assert [(e.detail["format"], e.detail["of"], e.session_id) for e in entries] == [
        ("csv", "session", finished["id"]),
        ("json", "session", finished["id"]),
        ("pdf", "session", finished["id"]),
        ("pdf", "patient", None),
    ]
    assert all(e.clinician_id is not None and e.patient_id == patient["id"] for e in entries)


def test_unknown_ids_are_404(client, auth):
    for url in [*exports(999), "/api/patients/999/report.pdf"]:
        response = client.get(url, headers=auth)
        assert response.status_code == 404 and "999" in response.json()["detail"]


def test_command_line_writes_session_and_patient_reports(
    client, auth, finished, settings, tmp_path, db
):
    url = ["--database-url", settings.database_url]
    session_pdf, patient_pdf = tmp_path / "session.pdf", tmp_path / "patient.pdf"
    assert (
        cli.main(["report", "--session", str(finished["id"]), "--out", str(session_pdf), *url]) == 0
    )
    assert cli.main(["report", "--patient", "P-001", "--out", str(patient_pdf), *url]) == 0
    assert session_pdf.read_bytes().startswith(b"%PDF") and patient_pdf.read_bytes()[:4] == b"%PDF"
    assert cli.main(["report", "--patient", "nobody", "--out", str(tmp_path / "x.pdf"), *url]) == 1
    via = [e.detail.get("via") for e in storage.audit_log(db) if e.action == "export"]
    assert via == ["command line", "command line"]


def test_reports_give_times_in_the_clinic_time_zone(client, auth, finished, settings, tmp_path):
    settings.clinic_timezone = "Pacific/Auckland"  # the app reads its settings per request
    clinic = client.get("/api/clinic", headers=auth).json()
    assert clinic == {"name": settings.clinic_name, "timezone": "Pacific/Auckland"}
    words = pdf_text(
        client.get(f"/api/sessions/{finished['id']}/report.pdf", headers=auth).content, tmp_path
    )
    assert "NZDT" in words and "UTC" not in words  # December: New Zealand daylight time
    stamp = data.Provenance("c", "g", zone=ZoneInfo("Pacific/Auckland"))
    assert stamp.at(datetime(2026, 12, 16, 9, 0, tzinfo=UTC)) == "2026-12-16 22:00:00 NZDT"

"""The contracts the service shares with its clients have one source, `backend.contracts`:
the OpenAPI schema lists their values, ``/constants.js`` serves them to the dashboard, and no
dashboard module spells one by hand."""

import json
import re
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.contracts import (
    ENDED_STATES,
    LIVE_STATES,
    REAL_PATIENT_TASKS,
    AuditAction,
    CloseCode,
    EndReason,
    ErrorCode,
    PauseReason,
    Role,
    SessionState,
    TaskKind,
    Verdict,
)
from personalizer.verdict import VERDICTS

FRONTEND = Path(__file__).resolve().parents[2] / "frontend_static"
ENUMS = (
    ErrorCode,
    SessionState,
    EndReason,
    PauseReason,
    CloseCode,
    TaskKind,
    Role,
    Verdict,
    AuditAction,
)
WORDS = (ErrorCode, SessionState, EndReason, PauseReason, TaskKind, Role, Verdict)
"""The enums of words (the close codes are numbers; the audit actions share their words with
the lifecycle's routes, start, pause, hold…, and have a check of their own below)."""
KEYED = (EndReason, PauseReason, TaskKind, Verdict)
"""The enums the dashboard keys its wording on (``{[Verdict.converged]: "…"}``)."""


@pytest.fixture(scope="module")
def app_client(tmp_path_factory):
    """The app without its lifespan: the schema and /constants.js need no database."""
    from backend.settings import Settings

    folder = tmp_path_factory.mktemp("contracts")
    settings = Settings(database_url=f"sqlite:///{folder / 'db'}", data_dir=folder)
    return TestClient(create_app(settings))


def exports(module: str) -> dict[str, object]:
    found = re.findall(r"^export const (\w+) = Object\.freeze\((.*)\);$", module, re.M)
    return {name: json.loads(value) for name, value in found}


def test_constants_js_serves_every_contract_from_its_enum(app_client):
    answer = app_client.get("/constants.js")
    assert answer.status_code == 200
    assert answer.headers["content-type"].startswith("text/javascript")
    served = exports(answer.text)
    expected = {kind.__name__: {m.name: m.value for m in kind} for kind in ENUMS}
    expected |= {"LIVE_STATES": list(LIVE_STATES), "ENDED_STATES": list(ENDED_STATES)}
    expected |= {"REAL_PATIENT_TASKS": sorted(REAL_PATIENT_TASKS)}
    assert served == expected


def test_the_openapi_schema_lists_the_same_values(app_client):
    schemas = app_client.get("/openapi.json").json()["components"]["schemas"]

    def values(model: str, field: str) -> list[str]:
        prop = schemas[model]["properties"][field]
        typed = next(o for o in prop.get("anyOf", [prop]) if o.get("type") != "null")
        return (
            typed["enum"] if "enum" in typed else schemas[typed["$ref"].rsplit("/", 1)[1]]["enum"]
        )

    assert values("ErrorOut", "code") == [c.value for c in ErrorCode]
    assert values("ErrorOut", "state") == [s.value for s in SessionState]
    assert values("SessionOut", "state") == [s.value for s in SessionState]
    assert values("SessionOut", "end_reason") == [r.value for r in EndReason]
    assert values("SessionOut", "pause_reason") == [r.value for r in PauseReason]
    assert values("SessionOut", "task") == [t.value for t in TaskKind]
    assert values("ClinicianOut", "role") == [r.value for r in Role]
    assert values("ResultOut", "verdict") == [v.value for v in Verdict]
    assert values("PatientOut", "personalized_verdict") == [v.value for v in Verdict]
    assert values("AuditOut", "action") == [a.value for a in AuditAction]
    audit = app_client.get("/openapi.json").json()["paths"]["/api/audit"]["get"]
    [action] = [p for p in audit["parameters"] if p["name"] == "action"]
    typed = next(o for o in action["schema"]["anyOf"] if o.get("type") != "null")
    assert schemas[typed["$ref"].rsplit("/", 1)[1]]["enum"] == [a.value for a in AuditAction]
    assert set(Verdict) == set(VERDICTS)  # the personalizer's own list


def hand_spelled(source: str) -> list[str]:
    """Contract values a JavaScript module compares with, collects or keys on by hand."""
    words = {m.value for kind in WORDS for m in kind}
    quoted = r'"([a-z-]+)"'
    found = re.findall(
        rf"[!=]==\s*{quoted}|{quoted}\s*[!=]==|case\s+{quoted}|value:\s*{quoted}", source
    )
    found = [next(filter(None, groups)) for groups in found]
    found += [
        w for s in re.findall(r"new Set\(\[([^\]]*)\]", source) for w in re.findall(quoted, s)
    ]
    paired = {m.value for kind in (TaskKind, Role) for m in kind}
    found += [w for w in re.findall(rf"\[\s*{quoted}\s*,", source) if w in paired]  # [value, words]
    keys = {m.value for kind in KEYED for m in kind}
    named = re.findall(r'^\s*"?([a-z][a-z-]*)"?\s*:', source, re.M)  # quoted or bare keys
    found += [k for k in named if k in keys]
    spelled = [w for w in found if w in words]
    numbers = r"(\d{4})"
    closes = re.findall(rf"(?:[!=]==|close\()\s*{numbers}\b|\b{numbers}\s*[!=]==", source)
    spelled += [n for groups in closes for n in groups if n and int(n) in set(CloseCode)]
    return spelled


def test_no_dashboard_module_spells_a_contract_by_hand():
    modules = [p for p in FRONTEND.rglob("*.js") if "vendor" not in p.parts]
    assert len(modules) > 20
    spelled = {str(p.relative_to(FRONTEND)): hand_spelled(p.read_text()) for p in modules}
    assert {name: found for name, found in spelled.items() if found} == {}


def test_the_check_sees_each_way_of_spelling_one():
    source = """
        if (state === "paused") x();
        if ("wrong-credentials" !== code) y();
        const LIVE = new Set(["running", "paused"]);
        const WORDS = {
          "too-many-failed-reaches": "too many",
        };
        if (close.code === 4401) z();
        socket.close(1000, "bye");
        const RETRY_MS = [500, 1000, 4000];
        const TASKS = {
          kinematic: "Simulated arm",
        };
        const ROLES = [["admin", "Administrator"]];
        h("input", { value: "connected" });
        if (result.verdict !== "not-found") w();
    """
    assert sorted(hand_spelled(source)) == sorted(
        [
            "paused",
            "wrong-credentials",
            "running",
            "paused",
            "too-many-failed-reaches",
            "4401",
            "1000",
            "kinematic",
            "admin",
            "connected",
            "not-found",
        ]
    )


def test_the_dashboard_words_every_pause_reason():
    """A session the service paused says why in words (format.js's PAUSE_WORDS), whatever the
    reason."""
    source = (FRONTEND / "format.js").read_text()
    words = source[source.index("export const PAUSE_WORDS") :].split("};")[0]
    assert [r.name for r in PauseReason if f"[PauseReason.{r.name}]:" not in words] == []


def words_per_action(source: str) -> dict[str, str]:
    """The audit page's ``ACTIONS``: each ``[AuditAction.name]: "words"`` entry, by name; an
    entry keyed otherwise (by hand, or by another enum) is listed under its key as written."""
    block = source[source.index("const ACTIONS = {") :].split("};")[0]
    entries = re.findall(r'^\s*(\[[^\]]*\]|"[^"]*"|[\w-]+)\s*:\s*"([^"]*)",?$', block, re.M)
    return {re.sub(r"^\[AuditAction\.(\w+)\]$", r"\1", key): words for key, words in entries}


def test_the_audit_page_words_every_action_and_no_other():
    """Every action the service writes reads in words on the audit page (and is offered as a
    filter); a word for an action that does not exist fails too."""
    words = words_per_action((FRONTEND / "views" / "audit.js").read_text())
    actions = {a.name for a in AuditAction}
    assert {"without words": actions - set(words), "no such action": set(words) - actions} == {
        "without words": set(),
        "no such action": set(),
    }
    assert all(words.values())


def test_the_audit_words_check_sees_a_missing_or_a_stray_action():
    source = """
        const ACTIONS = {
          [AuditAction.sign_in]: "Signed in",
          [AuditAction.sign_up]: "Signed up",
          "note": "Added a note",
        };
    """
    words = words_per_action(source)
    assert words == {"sign_in": "Signed in", "sign_up": "Signed up", '"note"': "Added a note"}
    assert set(words) - {a.name for a in AuditAction} == {"sign_up", '"note"'}

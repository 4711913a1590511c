"""The patient report: the clinical record (every session with the real patient, the
personalized θ over time, the latest session), then the simulated practice sessions apart."""

from collections.abc import Sequence

from reportlab.lib.units import mm
from reportlab.platypus import CondPageBreak, Flowable

from backend.views.reports import figures, layout
from backend.views.reports.data import PatientReport
from backend.views.reports.layout import TEXT_WIDTH, key_values, table, text
from backend.views.reports.summary import facts, heading, reach_count, result, task_and_method
from storage import FittingSession


def _patient(report: PatientReport) -> Flowable:
    p = report.patient
    body = ", ".join(
        f"{name} {value:g} cm"
        for name, value in (("upper arm", p.upper_arm_cm), ("forearm", p.forearm_cm))
        if value is not None
    )
    amputation = " ".join(str(v) for v in (p.side, p.amputation_level) if v)
    if p.residual_limb_cm is not None:
        amputation += f"{', ' if amputation else ''}residual limb {p.residual_limb_cm:g} cm"
    serial = p.prosthesis_serial and f"serial {p.prosthesis_serial}"
    prosthesis = ", ".join(v for v in (p.prosthesis_model, serial) if v)
    latest = report.personalized
    finished = sum(s.state == "finished" for s in report.sessions)
    practice = f"; {len(report.practice)} practice (simulated)" if report.practice else ""
    return key_values(
        [
            ("Clinic", report.provenance.clinic),
            ("Patient code", p.code),
            ("Amputation", amputation or "—"),
            ("Model segments (kinematic)", body or "—"),
            ("Prosthesis", prosthesis or "—"),
            ("Record created", report.provenance.at(p.created_at)),
            ("Sessions", f"{len(report.sessions)} ({finished} finished){practice}"),
            (
                "Personalized θ now",
                f"{latest.theta:.3f}, accepted from session #{latest.session_id} "
                f"({report.provenance.at(latest.created_at)})"
                if latest
                else "none yet: no result has been accepted",
            ),
            ("θ on the prosthesis", _on_prosthesis(report)),
        ]
    )


def _on_prosthesis(report: PatientReport) -> str:
    """Each θ the prosthesis acknowledged, newest first: "1.750 on SE-1 since …"."""
    if not report.prosthesis:
        return "none sent yet"
    return "; ".join(
        f"{c.theta:.3f} on {c.serial} since {report.provenance.at(c.acknowledged_at)} "
        f"(session #{c.session_id})"
        for c in reversed(report.prosthesis)
    )


_DECISION = {True: "accepted", False: "rejected", None: "—"}


def _sessions(report: PatientReport, sessions: Sequence[FittingSession]) -> Flowable:
    rows = [("#", "created", "clinician", "task", "state", "reaches", "θ", "verdict", "decision")]
    for s in sessions:
        found = s.result
        rows.append(
            (
                str(s.id),
                report.provenance.at(s.created_at, seconds=False),
                report.clinicians[s.clinician_id].display_name,
                task_and_method(s),
                str(s.state),
                reach_count(found) if found else f"{s.next_iteration - 1} so far",
                f"{found['theta']:.3f}" if found else "—",
                found["verdict"].replace("-", " ") if found else "—",
                _DECISION[s.accepted],
            )
        )
    widths = (7 * mm, 24 * mm, 24 * mm, 30 * mm, 15 * mm, 21 * mm, 12 * mm, 21 * mm)
    return table(rows, (*widths, TEXT_WIDTH - sum(widths)), header=True)


def story(report: PatientReport) -> list[Flowable]:
    parts: list[Flowable] = [
        text(f"Patient report — {report.patient.code}", "title"),
        heading("Patient"),
        _patient(report),
        heading("Sessions"),
    ]
    if not report.sessions:
        return [*parts, text("No fitting session with the patient yet."), *_practice(report)]
    parts += [
        _sessions(report, report.sessions),
        text(
            "Newest first. Reaches: scored, and failed ones repeated; θ: the session's result "
            "(the patient's θ only when accepted).",
            "small",
        ),
        heading("Results and the accepted θ over time"),
    ]
    if any(s.result for s in report.sessions):
        parts.append(layout.FigureSlot(figures.history_figure(report)))
    else:
        parts.append(text("No session has ended: no result yet."))
    latest = report.latest
    parts += [
        CondPageBreak(90 * mm),
        heading(f"Latest session: #{latest.session.id}"),
        facts(latest),
        *result(latest),
        text(
            f"Plots and the fitted map: the report of session #{latest.session.id}.",
            "small",
        ),
        *_practice(report),
    ]
    return parts


def _practice(report: PatientReport) -> list[Flowable]:
    """Simulated sessions: listed apart, never part of the clinical record above."""
    if not report.practice:
        return []
    return [
        heading("Practice sessions (simulated, not the patient)"),
        _sessions(report, report.practice),
        text(
            "A simulated person or arm did these reaches, not the patient: they are not part of "
            "the clinical record (nor of its FHIR export).",
            "small",
        ),
    ]


def render(report: PatientReport) -> bytes:
    subject = f"patient {report.patient.code}"
    return layout.build(story(report), "Patient report", subject, report.provenance)

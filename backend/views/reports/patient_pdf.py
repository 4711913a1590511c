"""The patient report: every session, the personalized θ over time, the latest session."""

from reportlab.lib.units import mm
from reportlab.platypus import CondPageBreak, Flowable

from backend.views.reports import figures, layout
from backend.views.reports.data import PatientReport
from backend.views.reports.layout import TEXT_WIDTH, key_values, table, text
from backend.views.reports.summary import facts, heading, reach_count, result


def _patient(report: PatientReport) -> Flowable:
    p = report.patient
    body = ", ".join(
        f"{name} {value:g} cm"
        for name, value in (("upper arm", p.upper_arm_cm), ("forearm", p.forearm_cm))
        if value is not None
    )
    latest = report.personalized
    finished = sum(s.state == "finished" for s in report.sessions)
    return key_values(
        [
            ("Clinic", report.provenance.clinic),
            ("Patient code", p.code),
            ("Side, segments", ", ".join(v for v in (p.side, body) if v) or "—"),
            ("Record created", report.provenance.at(p.created_at)),
            ("Sessions", f"{len(report.sessions)} ({finished} finished)"),
            (
                "Personalized θ now",
                f"{latest.theta:.3f}, accepted from session #{latest.session_id} "
                f"({report.provenance.at(latest.created_at)})"
                if latest
                else "none yet: no result has been accepted",
            ),
        ]
    )


_DECISION = {True: "accepted", False: "rejected", None: "—"}


def _sessions(report: PatientReport) -> Flowable:
    rows = [("#", "created", "clinician", "task", "state", "reaches", "θ", "verdict", "decision")]
    for s in report.sessions:
        found = s.result
        rows.append(
            (
                str(s.id),
                report.provenance.at(s.created_at, seconds=False),
                report.clinicians[s.clinician_id].display_name,
                f"{s.task_kind}, {s.personalizer_kind}",
                str(s.state),
                reach_count(found) if found else f"{s.next_iteration - 1} so far",
                f"{found['theta']:.3f}" if found else "—",
                found["verdict"] if found else "—",
                _DECISION[s.accepted],
            )
        )
    widths = (7 * mm, 27 * mm, 27 * mm, 30 * mm, 15 * mm, 21 * mm, 12 * mm, 21 * mm)
    return table(rows, (*widths, TEXT_WIDTH - sum(widths)), header=True)


def story(report: PatientReport) -> list[Flowable]:
    parts: list[Flowable] = [
        text(f"Patient report — {report.patient.code}", "title"),
        heading("Patient"),
        _patient(report),
        heading("Sessions"),
    ]
    if not report.sessions:
        return [*parts, text("The patient has no fitting session yet.")]
    parts += [
        _sessions(report),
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
    ]
    return parts


def render(report: PatientReport) -> bytes:
    subject = f"patient {report.patient.code}"
    return layout.build(story(report), "Patient report", subject, report.provenance)

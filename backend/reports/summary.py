"""A session in words: its identity card and its result, for the session and patient reports."""

from datetime import datetime, timedelta

from reportlab.platypus import Flowable

from backend.reports.data import SessionReport
from backend.reports.layout import key_values, text
from personalizer.preference_map import PreferenceMap
from storage import FittingSession, SessionState, TaskKind


def when(moment: datetime | None) -> str:
    return f"{moment:%Y-%m-%d %H:%M:%S} UTC" if moment else "—"


def how_long(span: timedelta | None) -> str:
    if span is None:
        return "—"
    minutes, seconds = divmod(round(span.total_seconds()), 60)
    return f"{minutes} min {seconds} s"


def number(value: float | None, digits: int = 1) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def span(session: FittingSession) -> str:
    if session.started_at is None:
        return "not started"
    return f"{when(session.started_at)} – {when(session.ended_at) if session.ended_at else 'open'}"


_NOT_FINISHED = {
    SessionState.created: "has not started",
    SessionState.running: "is still running",
    SessionState.paused: "is paused",
    SessionState.stopped: "was stopped",
    SessionState.failed: "failed",
}


def heading(words: str) -> Flowable:
    return text(words, "h2")


def task_description(session: FittingSession) -> str:
    subject, seed = session.subject or {}, session.seed
    pace = f", {session.speed:g} reaches/s" if session.speed else ", real time"
    if session.task_kind == TaskKind.simulated:
        name = f"subject {subject['name']}" if "name" in subject else "given parameters"
        return f"simulated grey-box person ({name}, seed {seed}{pace})"
    if session.task_kind == TaskKind.kinematic:
        arm = subject.get("arm", {})
        upper, forearm = arm.get("upper_arm_m", 0), arm.get("forearm_m", 0)
        lengths = f"upper arm {upper:.2f} m, forearm {forearm:.2f} m"
        return f"simulated kinematic arm ({lengths}, seed {seed}{pace})"
    return "connected device (VR application or prosthesis)"


def optimum(fitted: PreferenceMap | None) -> str:
    """θ* of the fitted map with its interval, or why there is none."""
    if fitted is None:
        return "no fit (too few scored reaches or θ values)"
    if fitted.theta_star is None:
        return "none: the fitted map is not concave"
    if fitted.theta_star_interval is None:
        return (
            f"{fitted.theta_star:.3f}, interval undetermined: the curvature λ0 is only "
            f"{-fitted.curvature_z:.1f} standard errors below 0"
        )
    low, high = fitted.theta_star_interval
    level = f"{fitted.confidence:.0%}"
    return f"{fitted.theta_star:.3f} ({level} interval {low:.3f} – {high:.3f}, delta method)"


def facts(report: SessionReport) -> Flowable:
    """Who, when and what."""
    s, clinician = report.session, report.clinician
    return key_values(
        [
            ("Clinic", report.provenance.clinic),
            ("Clinician", f"{clinician.display_name} ({clinician.email})"),
            ("Patient code", report.patient.code),
            ("Session", f"#{s.id}, created {when(s.created_at)}, now {s.state}"),
            ("Started – ended", span(s)),
            ("Duration", how_long(report.duration)),
            ("Task", task_description(s)),
            ("Personalizer", f"{s.personalizer_kind}; θ̂ at the start {s.start_theta:.3f}"),
            ("Planned reaches", str(s.planned_iterations)),
        ]
    )


def result(report: SessionReport) -> list[Flowable]:
    """The personalized θ, its convergence by the stated rule, and the scores that back it."""
    s, evidence = report.session, report.evidence
    if s.state == SessionState.finished:
        headline = f"Personalized θ = {s.personalized_theta:.3f}"
        converged = "yes" if s.converged else "no"
    else:
        headline = f"No personalized θ: the session {_NOT_FINISHED[s.state]} (θ̂ {s.theta_hat:.3f})"
        converged = "not decided: the session did not finish"
    rule = evidence["rule"]
    if evidence.get("spread") is not None:
        rule += f"; largest deviation {evidence['spread']:.3f}"
    reaches = (
        f"{len(report.scored)} scored reaches, {len(report.discarded)} discarded "
        f"({len(report.iterations)} in all)"
    )
    return [
        text(headline, "result"),
        key_values(
            [
                ("Converged", converged),
                ("Convergence rule", rule),
                ("Reaches", reaches),
                ("Mean score, first 10", number(evidence.get("mean_score_first_10"))),
                ("Mean score, last 10", number(evidence.get("mean_score_last_10"))),
                ("Fitted map optimum θ*", optimum(report.preference_map)),
            ]
        ),
    ]

"""A session in words: its identity card and its result, for the session and patient reports."""

from datetime import timedelta

from reportlab.platypus import Flowable

from backend.views.reports.data import Provenance, SessionReport
from backend.views.reports.layout import key_values, lines, text
from personalizer import registry
from personalizer.preference_map import MIN_OPTIMUM_REACHES, PreferenceMap
from storage import EndReason, FittingSession, SessionState, Signature, TaskKind


def how_long(span: timedelta | None) -> str:
    if span is None:
        return "—"
    minutes, seconds = divmod(round(span.total_seconds()), 60)
    return f"{minutes} min {seconds} s"


def number(value: float | None, digits: int = 1) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def span(session: FittingSession, clock: Provenance) -> str:
    if session.started_at is None:
        return "not started"
    ended = clock.at(session.ended_at) if session.ended_at else "open"
    return f"{clock.at(session.started_at)} – {ended}"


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
        name = f"study participant {subject['name']}" if "name" in subject else "own model"
        return f"simulated person ({name}, seed {seed}{pace})"
    if session.task_kind == TaskKind.kinematic:
        arm = subject.get("arm", {})
        upper, forearm = arm.get("upper_arm_m", 0), arm.get("forearm_m", 0)
        lengths = f"upper arm {upper:.2f} m, forearm {forearm:.2f} m"
        return f"simulated kinematic arm ({lengths}, seed {seed}{pace})"
    if session.task_kind == TaskKind.imported:
        return "imported: recorded by another system, read from a file (read-only)"
    return "connected device (VR application or prosthesis)"


TASK_WORDS = {
    TaskKind.simulated: "simulated person",
    TaskKind.kinematic: "simulated arm",
    TaskKind.connected: "connected device",
    TaskKind.imported: "imported",
}
"""Each task in a few words, for a table's cell."""


def task_and_method(session: FittingSession) -> str:
    """ "simulated arm; Preference curve": the task and the method in words, for a table."""
    method = registry.PLAIN_WORDS.get(session.tuning, (session.tuning,))[0]
    return f"{TASK_WORDS.get(session.task_kind, session.task_kind)}; {method}"


def safe_range(session: FittingSession) -> str:
    return (
        f"θ from {session.theta_min:g} to {session.theta_max:g}, "
        f"at most {session.max_step:g} a reach"
    )


def optimum(fitted: PreferenceMap | None) -> str:
    """θ* of the fitted map with its interval, or why there is none."""
    if fitted is None:
        return "no fit (too few scored reaches or θ values)"
    if fitted.reaches < MIN_OPTIMUM_REACHES:
        return f"none: it needs at least {MIN_OPTIMUM_REACHES} scored reaches"
    if fitted.theta_star is None:
        return "none: the fitted map is not concave"
    if fitted.theta_star_interval is None:
        return f"{fitted.theta_star:.3f}, interval undetermined: {undetermined(fitted)}"
    low, high = fitted.theta_star_interval
    level = f"{fitted.confidence:.0%}"
    return f"{fitted.theta_star:.3f} ({level} interval {low:.3f} – {high:.3f})"


def undetermined(fitted: PreferenceMap) -> str:
    """Why θ* has no interval, in words."""
    found = fitted.optimum
    if found.curvature_z >= -fitted.t_quantile:
        return f"the curvature λ0 is only {-found.curvature_z:.1f} standard errors below 0"
    return "near θ* the scores show no maximum of their own (the map's shape cannot be checked)"


def method_label(name: str) -> str:
    """A personalizer's human name (registry.PLAIN_WORDS), its registry name beside it."""
    label = registry.PLAIN_WORDS.get(name, (name,))[0]
    return f"{label} ({name})" if label != name else name


def facts(report: SessionReport) -> Flowable:
    """Who, when and what."""
    s, clinician, clock = report.session, report.clinician, report.provenance
    return key_values(
        [
            ("Clinic", report.provenance.clinic),
            ("Clinician", f"{clinician.display_name} ({clinician.email})"),
            ("Patient code", report.patient.code),
            ("Session", f"#{s.id}, created {clock.at(s.created_at)}, now {s.state}"),
            ("Started – ended", span(s, clock)),
            ("Duration", how_long(report.duration)),
            ("Task", task_description(s)),
            ("Method", f"{method_label(s.tuning)}; started at θ {s.start_theta:.3f}"),
            ("Planned reaches", str(s.planned_iterations)),
            ("Safe range", safe_range(s)),
        ]
    )


VERDICT_WORDS = {
    "converged": "converged: the estimate settled and its 95 % interval is narrow",
    "not-converged": "not converged: the session did not settle on a confident θ",
    "not-found": "not found: the session's data do not show a best θ inside what was tried",
}
"""Each verdict in a clinician's words."""
ADVICE = {
    "converged": "Accept it, or choose another θ inside the range applied.",
    "not-converged": "Consider a longer session before accepting it.",
    "not-found": "Check the task and the patient's set-up, then run another session.",
}
"""What to do next, by verdict."""


def reach_count(result: dict) -> str:
    """ "150 scored, 4 repeated": every failed reach is repeated at the same θ."""
    scored, repeated = result.get("scored_reaches", 0), result.get("repeated_reaches", 0)
    return f"{scored} scored, {repeated} repeated" if repeated else f"{scored} scored"


def interval(result: dict) -> str:
    if result.get("lower") is None:
        return "no interval: the personalizer reports no uncertainty"
    return f"{result['lower']:.3f} – {result['upper']:.3f} (95 %), sd {result['sd']:.3f}"


def headline(report: SessionReport) -> str:
    s, result = report.session, report.result
    if report.synergy is not None:
        who = report.decided_by.display_name if report.decided_by else "an earlier version"
        if report.superseded_by is not None:
            return (
                f"θ = {report.synergy.theta:.3f}, accepted by {who}; no longer the patient's θ:"
                f" session {report.superseded_by}'s acceptance replaced it"
            )
        return f"Personalized θ = {report.synergy.theta:.3f}, accepted by {who}"
    if s.accepted is False:
        return f"Result θ = {result['theta']:.3f}, rejected: not the patient's θ"
    if s.accepted:
        return f"Result θ = {result['theta']:.3f}, accepted, then revoked: not the patient's θ"
    if s.state in (SessionState.finished, SessionState.stopped):
        waiting = ": awaiting a clinician's decision" if s.state == SessionState.finished else ""
        return f"Recommended θ = {result['theta']:.3f}{waiting}"
    return f"No result yet: the session {_NOT_FINISHED[s.state]} (θ̂ {s.theta_hat:.3f} so far)"


def result(report: SessionReport) -> list[Flowable]:
    """The result with its interval and verdict in plain words, the decision, and the reaches
    it rests on."""
    s, found = report.session, report.result
    first, last = report.mean_scores
    rows = [
        ("Verdict", f"{VERDICT_WORDS[found['verdict']]} ({found['reason']})"),
        ("Interval", interval(found)),
        ("Ended because", END_WORDS.get(s.end_reason, "it has not ended")),
        ("Reaches", reach_count(found)),
        ("Mean score, first 10", number(first)),
        ("Mean score, last 10", number(last)),
    ]
    if s.state == SessionState.finished and s.accepted is None:  # advice only while undecided
        rows.insert(2, ("What to do", ADVICE[found["verdict"]]))
    if found.get("applied_range"):
        low, high = found["applied_range"]
        rows.insert(2, ("θ applied", f"{low:.3f} – {high:.3f}"))
    if report.held_stretches:
        spans = ", ".join(f"{a}–{b}" if a != b else str(a) for a, b in report.held_stretches)
        rows.append(("θ held by the clinician", f"reaches {spans}"))
    if s.accepted is not None and report.decided_by is not None:
        verb = "accepted" if s.accepted else "rejected"
        who = report.decided_by.display_name
        rows.append(("Decision", f"{verb} by {who}, {report.provenance.at(s.decided_at)}"))
    rows += [("Signed", signed(report, signature, name)) for signature, name in report.signatures]
    return [text(headline(report), "result"), key_values(rows)]


def signed(report: SessionReport, signature: Signature, name: str) -> str:
    """A signature as the record keeps it: who, when, the sentence they signed, and why."""
    why = f"; {'override' if signature.override else 'reason'}: {signature.reason}"
    return (
        f"{name}, {report.provenance.at(signature.at)}, confirmed with their password: "
        f"“{signature.meaning}”{why if signature.reason else ''}"
    )


END_WORDS = {
    EndReason.planned: "the planned reaches were done",
    EndReason.confident: "the result was confident (stop when confident)",
    EndReason.stopped: "a clinician stopped it",
    EndReason.too_many_failed_reaches: "too many reaches failed",
}


def notes(report: SessionReport) -> list[Flowable]:
    if not report.notes:
        return [text("No notes.")]
    clock = report.provenance
    # Paragraphs, not a table: a table row cannot break over a page, and a note may be long.
    return [
        flowable
        for n, author in report.notes
        for flowable in (
            text(f"{clock.at(n.at)}{_at_reach(n.reach)}, {author}", "small"),
            lines(n.text),
        )
    ]


def _at_reach(reach: int | None) -> str:
    return f", at reach {reach}" if reach else ""

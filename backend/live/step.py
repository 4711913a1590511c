"""One reach as a value: `step_reach(session, personalizer, reach) -> Outcome`.

Pure: it reads the session as one frozen value (`storage.LiveSession`), updates the
personalizer it is handed (kept warm by the caller), and says what follows; it touches no
database, gate or event. `Live.record` stores, answers and publishes what it returns.

The update: a failed reach (repeated at the same θ) is not shown to the personalizer; a
scored one is (at the θ applied, when a clinician holds θ elsewhere). The next θ is the
personalizer's, or the one a clinician holds, reached at the session's step at most and
inside its range (`task.SafeRange`): a personalizer that limits its own step is given the
session's, so on its own road its θ is taken as it is; while a clinician holds θ, and after a
release until the personalizer's θ is reached again, θ moves towards the held θ, then back.

What the reach leads to (`Outcome.ending`):
- *planned*: its planned scored reaches are done;
- a runaway guard: as many failed reaches as planned scored ones stop it
  (`too-many-failed-reaches`); `lifecycle.FAILED_IN_A_ROW` failed reaches in a row pause it
  for the clinician to look;
- *confident* (with `stop_when_confident`): the verdict over all the scored reaches has
  been converged for `verdict.CONFIRM` reaches in a row. That history is not part of the
  session value, so the step only says when it may be (`Outcome.may_be_confident`) and the
  caller asks `verdict.stop_now` of the stored reaches then.
"""

import dataclasses
import json
import math
from typing import Any

import msgspec

from backend.live.lifecycle import FAILED_IN_A_ROW
from backend.schemas import ReachAnswer, ReachIn
from personalizer import base, task, verdict
from storage import EndReason, LiveSession, SessionState
from storage.types import utcnow

PAUSE = "pause"
"""`Outcome.ending` when the reach pauses the session."""
_ENDS_IN = {
    EndReason.planned: SessionState.finished,
    EndReason.too_many_failed_reaches: SessionState.stopped,
    PAUSE: SessionState.paused,
}


@dataclasses.dataclass(frozen=True, slots=True)
class Outcome:
    """What one reach comes to, before anything is stored."""

    row: dict[str, Any]
    """The iteration row to store (its columns)."""
    session: LiveSession
    """The session after the reach: next index, θ and θ̂."""
    personalizer_state: str
    """The personalizer's changing state after the reach, as JSON text."""
    answer: ReachAnswer
    """What the device is told once the reach is stored (the state it leads to)."""
    ending: EndReason | str | None = None
    """The session ends for this reason, or pauses (`PAUSE`), or runs on (None)."""
    may_be_confident: bool = False
    """Ask the verdict over the stored reaches whether to end as confident."""


def answer(session: Any) -> ReachAnswer:
    """The next iteration and θ of a session (any object with its columns)."""
    return ReachAnswer(
        iteration=session.next_iteration,
        theta=task.SafeRange.of(session).clamp(session.theta),
        state=session.state,
    )


_ENCODER = msgspec.json.Encoder()


def encode(value: Any) -> str:
    """JSON text as storage keeps it (no NaN: it is not JSON). msgspec writes the same
    shortest round-trip floats as `json` at a twentieth of the cost, but writes NaN as null:
    text with a null is written again by `json`, which refuses a NaN."""
    text = _ENCODER.encode(value)
    if b"null" in text:
        return json.dumps(value, allow_nan=False, separators=(",", ":"))
    return text.decode()


def next_theta(
    p: base.Personalizer, applied: float, held: float | None, safe: task.SafeRange
) -> float:
    """θ for the reach after one made at `applied`: the personalizer's, or the one a clinician
    holds, reached at the session's step at most, inside its range (`safe`)."""
    return safe.step_towards(applied, held if held is not None else p.theta)


def step_reach(session: LiveSession, p: base.Personalizer, reach: ReachIn) -> Outcome:
    """Reach `reach.iteration` (the session's next) of `session`, applied to `p`, which is
    left updated. Raises ValueError for a score the personalizer refuses."""
    safe = task.SafeRange.of(session)
    applied = safe.clamp(session.theta)
    row: dict[str, Any] = {
        "session_id": session.id,
        "index": reach.iteration,
        "theta": applied,
        "theta_hat": session.theta_hat,
        "score": None,
        "end_error_cm": reach.end_error_cm,
        "reach_time_s": reach.reach_time_s,
        "discarded": reach.is_discarded,
        "held": session.held_theta is not None,
        "filtered_score": None,
        "gradient": None,
        "curvature": None,
        "uncertainty": None,
        "mode": None,
        "trajectory": reach.trajectory.model_dump(exclude_none=True) if reach.trajectory else None,
        "lsl_clock": reach.lsl_clock.model_dump() if reach.lsl_clock else None,
        "received_at": utcnow(),
    }
    if row["discarded"]:  # repeated at the same θ; the personalizer does not see it
        following = applied
    else:
        score = reach.score
        if score is None:
            score = task.score(reach.end_error_cm, reach.reach_time_s)
        own = p.theta
        p.update(score, theta=None if math.isclose(applied, own, abs_tol=1e-12) else applied)
        last = p.last
        row |= {
            "score": score,
            "theta_hat": last.theta_hat,
            "filtered_score": last.filtered_score,
            "gradient": last.gradient,
            "curvature": last.curvature,
            "mode": last.mode,
            "uncertainty": last.uncertainty,
        }
        following = next_theta(p, applied, session.held_theta, safe)
    after = dataclasses.replace(
        session,
        next_iteration=reach.iteration + 1,
        theta=following,
        theta_hat=row["theta_hat"],
        failed_in_a_row=session.failed_in_a_row + 1 if row["discarded"] else 0,
    )
    ending, may_be_confident = _ending(after, p, row["discarded"])
    told = answer(after)
    if ending is not None:
        told = told.model_copy(update={"state": _ENDS_IN[ending]})
    return Outcome(row, after, encode(p.changing_state), told, ending, may_be_confident)


def _ending(after: LiveSession, p: base.Personalizer, failed: bool) -> tuple[Any, bool]:
    scored = p.iteration - 1
    if failed:
        if after.next_iteration - 1 - scored >= after.planned_iterations:
            return EndReason.too_many_failed_reaches, False
        return (PAUSE if after.failed_in_a_row >= FAILED_IN_A_ROW else None), False
    if scored >= after.planned_iterations:
        return EndReason.planned, False
    return None, after.stop_when_confident and _narrow(p)


def _narrow(p: base.Personalizer) -> bool:
    """A cheap look before reading the session's rows: enough reaches and a narrow interval."""
    sd = p.last.uncertainty if p.last else None
    return (
        p.iteration - 1 >= verdict.WINDOW + verdict.CONFIRM - 1
        and sd is not None
        and verdict.Z_95 * sd <= verdict.CONFIDENT_HALF_WIDTH
    )

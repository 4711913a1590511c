"""Request and response bodies of the public API (docs/api.md), validated by pydantic.

Numbers are finite everywhere (``allow_inf_nan=False``): a NaN or ±inf is refused with 422
before any code sees it. Ids and counters fit a signed 32-bit integer (`MAX_ID`), the
smallest integer column of the two databases. Strings refuse control characters (a NUL
is not text, and PostgreSQL refuses to store one); only free text keeps tabs and newlines.
"""

import unicodedata
from collections.abc import Mapping
from datetime import UTC, datetime
from typing import Annotated, Any, Literal, Self

import numpy as np
from pydantic import (
    AfterValidator,
    AwareDatetime,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StrictBool,
    StrictFloat,
    StrictInt,
    model_validator,
)

from personalizer import THETA_MAX, THETA_MIN, registry, task
from personalizer.task import (
    COMPLETION_RADIUS_CM,
    HARD_MAX_STEP,
    MAX_STEP,
    REACH_TIME_MAX_S,
    THETA_HARD_MAX,
    THETA_HARD_MIN,
)
from personalizer.verdict import Verdict
from storage import (
    AmputationLevel,
    EndReason,
    FittingSession,
    Iteration,
    PauseReason,
    Role,
    SessionState,
    Side,
    Signed,
    TaskKind,
    identities,
)

SCORE_MAX = 0.25 * 10**2 / 0.25 + 16.67 * 3 / 0.5
"""The paper's score at its best (both terms at their maximum): 200.02."""


MAX_ID = 2**31 - 1
"""The largest id or iteration index: PostgreSQL's INTEGER (SQLite's is 64-bit)."""

CONTROL = r"\x00-\x08\x0b\x0c\x0e-\x1f\x7f"
"""Control characters refused in free text (tab, newline and carriage return are allowed)."""

LINE = rf"^[^{CONTROL}\t\n\r]*$"
Line = Annotated[str, Field(pattern=LINE)]
"""One line of text: no control character at all."""
Text = Annotated[str, Field(pattern=rf"^[^{CONTROL}]*$")]
Name = Annotated[Line, AfterValidator(identities.plain_name)]
"""A person's name: one line, no invisible character, no word of look-alike mixed scripts."""
"""Free text: lines, tabs, no other control character."""


def _in_utc(moment: datetime) -> datetime:
    try:
        return moment.astimezone(UTC)
    except OverflowError:
        raise ValueError("the moment lies outside the years 1 to 9999 in UTC") from None


Moment = Annotated[AwareDatetime, AfterValidator(_in_utc)]
"""A moment with its UTC offset (a plain date or a time without one is ambiguous), in UTC."""

PATIENT_CODE = r"^[A-Za-z0-9][A-Za-z0-9._-]*$"
"""ASCII letters and digits, then also '.', '_' and '-': after NFKC normalisation, so a
full-width "Ｐ-００１" is "P-001", while Cyrillic look-alikes and zero-width joiners are refused."""


def _nfkc(value: object) -> object:
    return unicodedata.normalize("NFKC", value) if isinstance(value, str) else value


class Strict(BaseModel):
    """A request body: exact JSON types (``true`` is not 1, ``"120"`` is not 120, and an
    integer field takes an integer literal: ``7.0`` is refused), no unknown field, finite
    numbers. (Pydantic's strict mode also wants Python tuples and enum members,
    which JSON cannot send: `Lax` marks those containers, their elements stay strict.)"""

    model_config = ConfigDict(allow_inf_nan=False, extra="forbid", strict=True)


Lax = Field(strict=False)
Pair = Annotated[tuple[StrictFloat, StrictFloat], Lax]
Triple = Annotated[tuple[StrictFloat, StrictFloat, StrictFloat], Lax]


class Out(BaseModel):
    model_config = ConfigDict(from_attributes=True)


class SignInForm(BaseModel):
    """The OAuth2 password flow's form (its other fields, such as ``grant_type``, are ignored)."""

    username: Annotated[Line, Field(max_length=254)]
    password: Annotated[Line, Field(max_length=200)]
    clinic_id: Annotated[int | None, Field(ge=1, le=MAX_ID)] = None
    """Needed only when the email and password are those of accounts in several clinics
    (a 409 ``clinic-needed`` lists them)."""


class Token(Out):
    access_token: str
    token_type: Literal["bearer"] = "bearer"
    expires_in: int
    """Seconds until the token expires."""


class ClinicianIn(Strict):
    email: Annotated[
        str,
        Field(min_length=3, max_length=254, pattern=rf"^[^@\s{CONTROL}]+@[^@\s{CONTROL}]+$"),
        AfterValidator(identities.normal_email),
    ]
    """Normalised (`storage.identities.normal_email`): the clinic's own account with this
    email or a look-alike of it is a 409."""
    display_name: Annotated[Name, Field(min_length=1, max_length=200)]
    password: Annotated[Line, Field(min_length=10, max_length=200)]
    role: Annotated[Role, Lax] = Role.clinician


class ClinicianOut(Out):
    id: int
    clinic_id: int
    email: str
    display_name: str
    role: Role
    active: bool


UPPER_ARM_CM = (24.0, 38.0)
FOREARM_CM = (29.0, 38.0)
"""Adult segment lengths (about the 5th percentile woman to the 95th percentile man) inside
which the kinematic patient reaches both targets and completes a session (its four corners
are run in `tests/backend/test_results.py`)."""


def _segment(limits: tuple[float, float], what: str) -> Any:
    low, high = limits

    def within(value: float) -> float:
        if not low <= value <= high:
            raise ValueError(f"{what} must be {low:g} to {high:g} cm (adult arms), got {value:g}")
        return value

    return Annotated[
        float,
        AfterValidator(within),
        Field(
            description=f"{what}, cm: {low:g} to {high:g}",
            json_schema_extra={"minimum": low, "maximum": high},
        ),
    ]


RESIDUAL_LIMB_CM = (1.0, 60.0)
"""A measured residual limb, acromion to its end (a short transhumeral one is a few cm)."""


class PatientFields(Strict):
    display_name: Annotated[Name | None, Field(max_length=200)] = None
    side: Annotated[Side | None, Lax] = None
    """The amputated side."""
    amputation_level: Annotated[AmputationLevel | None, Lax] = None
    residual_limb_cm: _segment(RESIDUAL_LIMB_CM, "residual limb, acromion to its end") | None = None
    """The measured residual limb: clinical, apart from the kinematic model's segments."""
    upper_arm_cm: _segment(UPPER_ARM_CM, "model upper arm, shoulder to elbow") | None = None
    """The kinematic model's upper-arm segment (the simulated arm and the 3D view)."""
    forearm_cm: _segment(FOREARM_CM, "model forearm, elbow to hand centre") | None = None
    """The kinematic model's forearm and hand (the prosthesis)."""
    prosthesis_model: Annotated[Line | None, Field(max_length=100)] = None
    prosthesis_serial: Annotated[Line | None, Field(min_length=1, max_length=64)] = None
    """The serial of the patient's prosthesis: where an accepted θ is sent."""
    notes: Annotated[Text | None, Field(max_length=5000)] = None


class PatientIn(PatientFields):
    code: Annotated[
        str,
        BeforeValidator(_nfkc),
        Field(
            min_length=1,
            max_length=64,
            pattern=PATIENT_CODE,
            json_schema_extra={"pattern": PATIENT_CODE},
        ),
    ]
    """Pseudonymous code: ASCII letters, digits, '.', '_' and '-' (`PATIENT_CODE`)."""


class LiveSessionOut(Out):
    """A running or paused session, as the patient list shows it."""

    id: int
    state: SessionState
    scored_reaches: int
    """Reaches scored so far (failed, repeated ones not counted)."""
    iterations: int
    """Scored reaches planned."""


class PatientOut(Out):
    id: int
    code: str
    display_name: str | None
    side: Side | None
    amputation_level: AmputationLevel | None = None
    residual_limb_cm: float | None = None
    upper_arm_cm: float | None
    forearm_cm: float | None
    prosthesis_model: str | None = None
    prosthesis_serial: str | None = None
    notes: str | None
    created_at: datetime
    personalized_theta: float | None = None
    """The patient's personalized θ: the newest one a clinician accepted, if any."""
    personalized_session_id: int | None = None
    """The session whose result that θ was accepted from."""
    personalized_verdict: Verdict | None = None
    """That session's verdict: a θ accepted from a result that had not converged says so."""
    last_session_at: datetime | None = None
    archived_at: datetime | None
    """When the patient was archived (out of the usual lists); null: not archived."""
    live_session: LiveSessionOut | None = None
    """The patient's running or paused session, if there is one."""


SUBJECT_MAGNITUDE = 1e4
"""The largest |parameter| of a simulated person (the paper's are below 600): its scores
stay finite numbers at every θ."""


class SubjectIn(Strict):
    """A grey-box simulated person: the parameters of `personalizer.patients.Subject`."""

    lam: Triple
    phi: Annotated[tuple[Pair, Pair], Lax]
    gamma: Pair
    psi: Pair = (1.0, 0.0)
    sigma: Annotated[float, Field(ge=0, le=100)] = 0.0

    @model_validator(mode="after")
    def _a_person(self) -> Self:
        if max(map(abs, (*self.lam, *self.gamma, *self.psi))) > SUBJECT_MAGNITUDE:
            raise ValueError(f"lam, gamma and psi must lie within ±{SUBJECT_MAGNITUDE:g}")
        if self.lam[0] >= 0:
            raise ValueError("lam[0] must be < 0: the preference map is concave")
        if np.abs(np.linalg.eigvals(np.array(self.phi))).max() >= 1:
            raise ValueError("phi must be stable (eigenvalues inside the unit circle)")
        return self


SETTING_MAGNITUDE = 1e6
Setting = (
    StrictBool
    | Annotated[StrictInt, Field(ge=-SETTING_MAGNITUDE, le=SETTING_MAGNITUDE)]
    | Annotated[float, Field(ge=-SETTING_MAGNITUDE, le=SETTING_MAGNITUDE)]
    | None
)
SettingValue = Setting | Annotated[list[Setting], Field(max_length=16)]
"""A personalizer setting: a bool, None, a finite number of magnitude at most 10⁶ (squares
and products of settings stay far from overflow), or a short list of them. Each personalizer
bounds what its values may cost (`personalizer.bayesopt.MAX_GRID_POINTS`,
`personalizer.bayes_quadratic.MAX_CANDIDATES`, …)."""


HardTheta = Annotated[float, Field(ge=THETA_HARD_MIN, le=THETA_HARD_MAX)]
"""A θ inside the hard limits: where a session's own range may reach."""


class SessionIn(Strict):
    task: Annotated[TaskKind, Lax]
    personalizer: Annotated[str | None, Field(max_length=64)] = None
    """A name from `personalizer.TUNINGS`; default: the product's default."""
    personalizer_settings: Annotated[dict[str, SettingValue] | None, Field(max_length=64)] = None
    """Overrides of the personalizer's settings, by field name."""
    iterations: Annotated[int, Field(ge=1, le=1000)] = 150
    """Scored reaches planned (discarded reaches are repeated and not counted)."""
    subject: Literal["A", "B"] | SubjectIn | None = None
    """Simulated tasks: a paper subject or given parameters (default A)."""
    seed: Annotated[int | None, Field(ge=0, lt=2**63)] = None
    """Simulated tasks: the noise seed (default: drawn, and stored)."""
    speed: Annotated[float | None, Field(gt=0, le=1000)] = None
    """Simulated tasks: reaches per second; absent = real time."""
    theta_min: HardTheta = THETA_MIN
    theta_max: HardTheta = THETA_MAX
    """The session's safe range: every θ it applies lies in it (inside the hard limits
    0.5-3.0, `theta_min` below `theta_max`; 422 `invalid-range` otherwise)."""
    max_step: Annotated[float, Field(gt=0, le=HARD_MAX_STEP)] = MAX_STEP
    """The largest change of θ between two reaches (at most 0.25)."""
    start_theta: HardTheta | None = None
    """Inside the session's range. Default: the patient's personalized (accepted) θ, else
    1.0 (either taken to the nearest θ of the range)."""
    stop_when_confident: bool = True
    """End the session once its verdict is converged and stays so."""


class ResultOut(Out):
    """What a session found (`personalizer.verdict`): the recommendation and its evidence."""

    theta: float
    """The recommended θ."""
    sd: float | None
    """Its standard deviation (θ units), where the personalizer reports one."""
    lower: float | None
    upper: float | None
    """Its 95 % interval."""
    verdict: Verdict
    reason: str
    """Why, in plain words."""
    applied_range: tuple[float, float] | None = None
    """The lowest and highest θ applied on a scored reach: where an accepted θ may lie."""
    acceptable: bool = False
    """Whether the recommendation itself may be accepted: it lies within the applied range,
    widened by the personalizer's probe amplitude (a θ the patient effectively tried)."""
    scored_reaches: int = 0
    repeated_reaches: int = 0
    """Failed (discarded) reaches, each repeated at the same θ."""


class SignatureOut(Out):
    """A clinician's signed decision on a session's result."""

    id: int
    action: Signed
    clinician_id: int
    signed_by: str
    """The clinician's display name."""
    meaning: str
    """The sentence they signed ("accepted θ = 1.750 as the patient's personalized θ")."""
    reason: str | None
    override: bool
    """Accepted although the verdict was not converged (the reason says why)."""
    theta: float | None
    at: datetime


class SessionOut(Out):
    id: int
    patient_id: int
    clinician_id: int
    task: TaskKind
    personalizer: str
    personalizer_settings: dict[str, Any]
    iterations: int
    seed: int | None
    subject: dict[str, Any] | None
    speed: float | None
    start_theta: float
    theta_min: float
    theta_max: float
    """The session's safe range: every θ it applies lies in it."""
    max_step: float
    """The largest change of θ between two reaches."""
    limits_that_bind: list[str]
    """Where the session's range and step keep its personalizer from what it does on its own,
    in words (empty: they do not)."""
    state: SessionState
    failure: str | None
    iteration: int
    """The index of the next expected reach."""
    theta: float
    """The θ to apply on that reach."""
    theta_hat: float
    stop_when_confident: bool
    prior_session_id: int | None
    """The session whose accepted θ this one started from and took as its prior."""
    held_theta: float | None
    """Where a clinician holds θ; null while the personalizer adapts it."""
    pause_reason: PauseReason | None
    """Why the service paused it (null when a clinician did, or when not paused)."""
    result: ResultOut | None
    """When finished or stopped."""
    end_reason: EndReason | None
    accepted: bool | None
    """A clinician's decision on the result: true (accepted), false (rejected), null (not yet)."""
    personalized_theta: float | None
    """The θ accepted from this session's result, if it was (and the acceptance stands)."""
    revoked_at: datetime | None = None
    """When the acceptance was revoked: accepted, then revoked (`accepted` stays true)."""
    superseded_by: int | None = None
    """The later session whose accepted θ replaced this one's as the patient's personalized
    synergy (this acceptance stands, but its θ is no longer the patient's)."""
    signatures: list[SignatureOut] = []
    """The signed decisions on its result, oldest first."""
    converged: bool | None
    """Whether the result's verdict is converged (null before there is a result)."""
    created_at: datetime
    started_at: datetime | None
    ended_at: datetime | None
    archived_at: datetime | None
    """When the session was archived (out of the usual lists); null: not archived."""
    device_connected: bool = False

    @classmethod
    def from_row(
        cls,
        session: FittingSession,
        *,
        accepted_theta: float | None,
        device_connected: bool,
        **decision: Any,
    ) -> Self:
        """The API's view of a session row; `accepted_theta` is the θ accepted from it;
        `decision`: its `signatures` and `revoked_at`, where it has any."""
        return cls.model_validate(
            cls.fields_of(session, accepted_theta=accepted_theta, device_connected=device_connected)
            | decision
        )

    @classmethod
    def fields_of(
        cls, session: Any, *, accepted_theta: float | None, device_connected: bool
    ) -> dict[str, Any]:
        """`from_row`'s fields, unvalidated, every one in order, a decided session's
        `signatures` and `revoked_at` left at their defaults: what the live path encodes
        itself for a reach's event (`backend.live.events`), from columns storage checked."""
        result = session.result
        return {
            name: getattr(session, name, field.default) for name, field in cls.model_fields.items()
        } | {
            "task": session.task_kind,
            "personalizer": session.tuning,
            "iterations": session.planned_iterations,
            "iteration": session.next_iteration,
            "personalized_theta": accepted_theta,
            "limits_that_bind": registry.limits_that_bind(
                session.tuning,
                task.SafeRange(session.theta_min, session.theta_max, session.max_step),
            ),
            "converged": None if result is None else result["verdict"] == "converged",
            "device_connected": device_connected,
        }


class IterationOut(Out):
    index: int
    theta: float
    theta_hat: float
    score: float | None
    end_error_cm: float | None
    reach_time_s: float | None
    discarded: bool
    filtered_score: float | None
    gradient: float | None
    curvature: float | None
    uncertainty: float | None
    """Standard deviation of θ̂ (θ units), where the personalizer reports one."""
    mode: str | None
    held: bool
    """θ was held by a clinician on this reach."""
    discard_reason: str | None
    """Why a failed reach was repeated: the miss, the time, or both (null when scored)."""
    received_at: datetime
    lsl_clock: dict[str, float] | None
    """The reach on LSL's clocks, when it came through `synergyfit lsl-bridge`."""

    @classmethod
    def from_row(cls, row: Iteration) -> Self:
        columns = {c: getattr(row, c) for c in cls.model_fields if hasattr(row, c)}
        reason = discard_reason(row.end_error_cm, row.reach_time_s) if row.discarded else None
        return cls.model_validate({**columns, "discard_reason": reason})

    @classmethod
    def fields_of(cls, row: Mapping[str, Any]) -> dict[str, Any]:
        """`from_row`'s fields, unvalidated, in order, of a row as the live path stores it (its
        columns' values): what it encodes itself for a reach's event."""
        fields = {name: row.get(name) for name in cls.model_fields}
        if row["discarded"]:
            fields["discard_reason"] = discard_reason(row["end_error_cm"], row["reach_time_s"])
        return fields


def discard_reason(end_error_cm: float | None, reach_time_s: float | None) -> str:
    """A failed reach in a clinician's words, the one wording every view shows (table, PDF,
    CSV; the 3D label, short for a phone, says only "failed, repeated"): missed by how much,
    too slow by how much, or both, with the task's thresholds; else the device's own verdict."""
    reasons = []
    if end_error_cm is not None and end_error_cm > COMPLETION_RADIUS_CM:
        miss = end_error_cm - COMPLETION_RADIUS_CM
        reasons.append(
            f"missed the {COMPLETION_RADIUS_CM:g} cm zone by {miss:.2f} cm "
            f"(ended {end_error_cm:.2f} cm from the target)"
        )
    if reach_time_s is not None and reach_time_s > REACH_TIME_MAX_S:
        reasons.append(
            f"too slow by {reach_time_s - REACH_TIME_MAX_S:.2f} s ({reach_time_s:.2f} s, "
            f"the limit is {REACH_TIME_MAX_S:g} s)"
        )
    return " and ".join(reasons) or "reported as failed by the device"


def _not_blank(value: str) -> str:
    if not value.strip():
        raise ValueError("must say something, not only spaces")
    return value.strip()


Reason = Annotated[Text, Field(min_length=1, max_length=2000), AfterValidator(_not_blank)]
"""A clinician's reason for a decision, in words."""
Password = Annotated[Line, Field(min_length=1, max_length=200)]
"""The signed-in clinician's password, signing a decision (checked like a sign-in)."""


class AcceptIn(Strict):
    password: Password
    theta: HardTheta | None = None
    """Another θ than the recommendation, inside the range the session applied."""
    override_reason: Reason | None = None
    """Needed when the verdict is not converged (else 409 `needs-override`): why accept it."""


class RejectIn(Strict):
    password: Password
    reason: Reason


class RevokeIn(Strict):
    password: Password
    reason: Reason


class ConfigureOut(Out):
    """Server → device: hold this θ from now on (an accepted θ, the decision it carries out)."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "type": "configure",
                    "configuration": 3,
                    "theta": 1.75,
                    "session": 7,
                    "decision": 12,
                    "serial": "SE-2231-0457",
                }
            ]
        }
    )

    type: Literal["configure"] = "configure"
    configuration: int
    """Acknowledge with this id."""
    theta: float
    session: int
    """The session whose accepted result θ is."""
    decision: int
    """The signed acceptance it carries out."""
    serial: str
    """The prosthesis it is for: a device with another serial does not apply it."""


class ConfiguredIn(Strict):
    """Device → server: the prosthesis now holds the configuration's θ."""

    configuration: Annotated[int, Field(ge=1, le=MAX_ID)]
    serial: Annotated[Line, Field(min_length=1, max_length=64)]


class ProsthesisConfigurationOut(Out):
    """Which θ is (or was) on which prosthesis, since when."""

    id: int
    serial: str
    theta: float
    session_id: int
    decision_id: int
    requested_at: datetime
    acknowledged_at: datetime | None
    """Since when the prosthesis holds θ; null while the device has not acknowledged it."""

    @classmethod
    def from_row(cls, row: Any) -> Self:
        columns = {c: getattr(row, c) for c in cls.model_fields if hasattr(row, c)}
        return cls.model_validate({**columns, "decision_id": row.signature_id})


class HoldIn(Strict):
    theta: HardTheta | None = None
    """Where to hold θ, inside the session's range (reached at the session's step); absent:
    the θ about to be applied."""


class NoteIn(Strict):
    text: Annotated[Text, Field(min_length=1, max_length=5000)]


class NoteOut(Out):
    id: int
    session_id: int
    clinician_id: int
    author: str
    """The clinician's display name."""
    text: str
    at: datetime
    reach: int | None = None
    """The session's last recorded reach when the note was written (null: before any)."""


Point = Triple


TRAJECTORY_SPAN_S = 60.0
"""The longest trajectory a reach may carry (a scored reach lasts at most 3 s)."""


class TrajectoryIn(Strict):
    """The arm over one reach, world frame (z forward, y up, x lateral; m, rad, s)."""

    t: Annotated[list[float], Field(min_length=2, max_length=2000)]
    hand: list[Point]
    shoulder: list[float] | None = None
    elbow: list[float] | None = None
    shoulder_position: list[Point] | None = None

    @model_validator(mode="after")
    def _same_length(self) -> Self:
        for name in ("hand", "shoulder", "elbow", "shoulder_position"):
            samples = getattr(self, name)
            if samples is not None and len(samples) != len(self.t):
                raise ValueError(
                    f"trajectory.{name} has {len(samples)} samples, t has {len(self.t)}"
                )
        if any(later < earlier for earlier, later in zip(self.t, self.t[1:], strict=False)):
            raise ValueError("trajectory.t must never decrease")
        if not self.t[-1] - self.t[0] <= TRAJECTORY_SPAN_S:
            raise ValueError(f"trajectory.t spans more than {TRAJECTORY_SPAN_S:.0f} s")
        return self


class LslClockIn(Strict):
    """When a reach bridged from Lab Streaming Layer happened, on LSL's clocks (docs/lsl.md)."""

    timestamp_s: float
    """The sample's LSL timestamp, on the sender's clock (its `local_clock()`), s."""
    offset_s: float
    """The bridge's `time_correction()` for the sender: timestamp + offset is on its clock."""
    received_s: float
    """The bridge's `local_clock()` when the sample arrived, s."""


class ReachIn(Strict):
    """One reach result from a device: the score, or the end error and time it is scored from.

    A reach over 3 s (or sent with ``discarded: true``) is recorded as discarded, does not
    move θ, and is repeated at the same θ.
    """

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"iteration": 1, "score": 142.5},
                {"iteration": 2, "end_error_cm": 1.8, "reach_time_s": 1.12},
                {"iteration": 3, "end_error_cm": 0.6, "reach_time_s": 3.4},
            ]
        }
    )

    iteration: Annotated[int, Field(ge=1, le=MAX_ID)]
    score: Annotated[float | None, Field(ge=0, le=SCORE_MAX)] = None
    end_error_cm: Annotated[float | None, Field(ge=0, le=1000)] = None
    reach_time_s: Annotated[float | None, Field(gt=0, le=600)] = None
    discarded: bool = False
    trajectory: TrajectoryIn | None = None
    lsl_clock: LslClockIn | None = None
    """Set by `synergyfit lsl-bridge`: the reach on LSL's clocks."""

    @model_validator(mode="after")
    def _score_or_measurements(self) -> Self:
        measured = (self.end_error_cm, self.reach_time_s)
        if self.score is not None and any(m is not None for m in measured):
            raise ValueError("send either score or end_error_cm and reach_time_s, not both")
        if self.score is None and not self.discarded and None in measured:
            raise ValueError("send score, or both end_error_cm and reach_time_s")
        return self

    @property
    def is_discarded(self) -> bool:
        return self.discarded or (self.reach_time_s or 0.0) > REACH_TIME_MAX_S


class ReachAnswer(Out):
    """What the device does next: reach `iteration` with synergy `theta`."""

    model_config = ConfigDict(
        json_schema_extra={"examples": [{"iteration": 2, "theta": 1.0141, "state": "running"}]}
    )

    iteration: int
    theta: float
    state: SessionState


class DeviceToken(Out):
    token: str
    """Valid only for this session's task endpoints; shown once."""
    task_url: str
    """The WebSocket path the device connects to (the token in its ``Authorization`` header,
    or as the subprotocol ``bearer.<token>``)."""

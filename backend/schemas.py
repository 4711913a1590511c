"""Request and response bodies of the public API (SPEC §5), validated by pydantic.

Numbers are finite everywhere (``allow_inf_nan=False``): a NaN or ±inf is refused with 422
before any code sees it.
"""

from datetime import datetime
from typing import Annotated, Any, Literal, Self

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from personalizer import THETA_MAX, THETA_MIN
from personalizer.task import REACH_TIME_MAX_S
from storage import SessionState, Side, TaskKind

SCORE_MAX = 0.25 * 10**2 / 0.25 + 16.67 * 3 / 0.5
"""The paper's score at its best (both terms at their maximum): 200.02."""


class Strict(BaseModel):
    model_config = ConfigDict(allow_inf_nan=False, extra="forbid")


class Out(BaseModel):
    model_config = ConfigDict(from_attributes=True)


class Token(Out):
    access_token: str
    token_type: Literal["bearer"] = "bearer"
    expires_in: int
    """Seconds until the token expires."""


class ClinicianIn(Strict):
    email: Annotated[str, Field(min_length=3, max_length=254, pattern=r"^[^@\s]+@[^@\s]+$")]
    display_name: Annotated[str, Field(min_length=1, max_length=200)]
    password: Annotated[str, Field(min_length=10, max_length=200)]
    role: Literal["clinician", "admin"] = "clinician"


class ClinicianOut(Out):
    id: int
    email: str
    display_name: str
    role: str
    active: bool


SegmentCm = Annotated[float, Field(gt=10, lt=80, description="cm")]


class PatientFields(Strict):
    display_name: Annotated[str | None, Field(max_length=200)] = None
    side: Side | None = None
    upper_arm_cm: SegmentCm | None = None
    """Residual limb: shoulder to elbow."""
    forearm_cm: SegmentCm | None = None
    """Prosthesis: elbow to hand centre."""
    notes: Annotated[str | None, Field(max_length=5000)] = None


class PatientIn(PatientFields):
    code: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9][\w.-]*$")]
    """Pseudonymous code: letters, digits, '.', '_' and '-'."""


class PatientOut(Out):
    id: int
    code: str
    display_name: str | None
    side: Side | None
    upper_arm_cm: float | None
    forearm_cm: float | None
    notes: str | None
    created_at: datetime
    personalized_theta: float | None = None
    """The θ of the patient's latest finished session, if any."""
    last_session_at: datetime | None = None


class SubjectIn(Strict):
    """A grey-box simulated person (SPEC §2)."""

    lam: tuple[float, float, float]
    phi: tuple[tuple[float, float], tuple[float, float]]
    gamma: tuple[float, float]
    psi: tuple[float, float] = (1.0, 0.0)
    sigma: Annotated[float, Field(ge=0, le=100)] = 0.0

    @model_validator(mode="after")
    def _a_person(self) -> Self:
        if self.lam[0] >= 0:
            raise ValueError("lam[0] must be < 0: the preference map is concave")
        if np.abs(np.linalg.eigvals(np.array(self.phi))).max() >= 1:
            raise ValueError("phi must be stable (eigenvalues inside the unit circle)")
        return self


class SessionIn(Strict):
    task: TaskKind
    personalizer: str | None = None
    """A name from `personalizer.TUNINGS`; default: the product's default."""
    personalizer_settings: dict[str, Any] | None = None
    """Overrides of the personalizer's settings, by field name."""
    iterations: Annotated[int, Field(ge=1, le=1000)] = 150
    """Scored reaches planned (discarded reaches are repeated and not counted)."""
    subject: Literal["A", "B"] | SubjectIn | None = None
    """Simulated tasks: a paper subject or given parameters (default A)."""
    seed: Annotated[int | None, Field(ge=0, lt=2**63)] = None
    """Simulated tasks: the noise seed (default: drawn, and stored)."""
    speed: Annotated[float | None, Field(gt=0, le=1000)] = None
    """Simulated tasks: reaches per second; absent = real time."""
    start_theta: Annotated[float | None, Field(ge=THETA_MIN, le=THETA_MAX)] = None
    """Default: the patient's last personalized θ, else 1.0."""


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
    state: SessionState
    failure: str | None
    iteration: int
    """The index of the next expected reach."""
    theta: float
    """The θ to apply on that reach."""
    theta_hat: float
    personalized_theta: float | None
    converged: bool | None
    created_at: datetime
    started_at: datetime | None
    ended_at: datetime | None
    device_connected: bool = False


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
    received_at: datetime


Point = tuple[float, float, float]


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
        return self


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

    iteration: Annotated[int, Field(ge=1)]
    score: Annotated[float | None, Field(ge=0, le=SCORE_MAX)] = None
    end_error_cm: Annotated[float | None, Field(ge=0, le=1000)] = None
    reach_time_s: Annotated[float | None, Field(gt=0, le=600)] = None
    discarded: bool = False
    trajectory: TrajectoryIn | None = None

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
    """The WebSocket path the device connects to (with ``?token=``)."""

"""Task sources: where a session's reaches come from.

``simulated`` (a grey-box person) and ``kinematic`` (a two-link arm) are simulated here: each
turns the session's stored task state and the θ to apply into the same reach message a
connected device sends (`ReachIn`) and the task's next state, so every reach, simulated or
real, takes one road through `Live.record`. ``connected`` reaches arrive over the
task endpoints instead.
"""

import dataclasses
import random
from typing import Any

from backend.schemas import ReachIn, SubjectIn
from personalizer import SUBJECTS, GreyBoxPatient, Subject
from personalizer.kinematic import Arm, KinematicPatient
from storage import Patient, TaskKind

REAL_TIME_PERIOD_S = {TaskKind.simulated: 2.0, TaskKind.kinematic: 2.5}
"""Seconds between reaches of a simulated session without a speed: a reach and a return."""


def new_seed() -> int:
    return random.SystemRandom().randrange(2**31)


def subject_parameters(subject: str | SubjectIn | None) -> dict[str, Any]:
    """The stored form of a grey-box subject: its full parameters, and its name if it has one."""
    if isinstance(subject, SubjectIn):
        return dataclasses.asdict(Subject.from_dict(subject.model_dump()))
    name = subject or "A"
    return {"name": name, **dataclasses.asdict(SUBJECTS[name])}


def patient_arm(patient: Patient) -> Arm:
    """The kinematic person with the patient's own segment lengths where known."""
    lengths = {
        "upper_arm_m": patient.upper_arm_cm and patient.upper_arm_cm / 100,
        "forearm_m": patient.forearm_cm and patient.forearm_cm / 100,
    }
    return Arm(**{k: v for k, v in lengths.items() if v})


def initial_task_state(
    task: TaskKind, subject: dict[str, Any] | None, seed: int | None
) -> dict[str, Any] | None:
    if task == TaskKind.simulated:
        person = Subject.from_dict(subject)
        return GreyBoxPatient(person, seed=seed).state
    if task == TaskKind.kinematic:
        return KinematicPatient(Arm.from_dict(subject["arm"]), seed=seed).state
    return None


SimulatedTask = GreyBoxPatient | KinematicPatient
"""The simulated person of a session: its `state` is what the session stores."""


def simulated_task(kind: TaskKind, task_state: dict[str, Any]) -> SimulatedTask:
    """The simulated person of a session from its stored task state."""
    if kind == TaskKind.simulated:
        return GreyBoxPatient.from_state(task_state)
    return KinematicPatient.from_state(task_state)


def simulated_reach(person: SimulatedTask, theta: float, index: int) -> ReachIn:
    """Reach `index` of a simulated session at `theta` (the person moves on: its `state` is
    the task's state after the reach)."""
    if isinstance(person, GreyBoxPatient):
        score = person.reach(theta)
        return ReachIn(iteration=index, score=min(max(score, 0.0), 200.02))
    reach = person.reach(theta, trajectory=True)
    return ReachIn(
        iteration=index,
        end_error_cm=reach.end_error_cm,
        reach_time_s=reach.reach_time_s,
        discarded=reach.discarded,
        trajectory=reach.trajectory,
    )

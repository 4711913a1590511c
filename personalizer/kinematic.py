"""A kinematic simulated patient: a seated two-link arm whose elbow follows the synergy.

World frame of the paper (V-C): z forward, y up, x lateral, origin on the floor under the
seat; metres, radians, seconds. The arm moves in the sagittal (y, z) plane at ``x = SIDE_X``.

Geometry. The shoulder is at ``SHOULDER = (SIDE_X, 1.20, 0.00)``; the targets are at chest
level, 0.10 m below it (``CHEST_Y = 1.10``): the start target 0.20 m in front of the chest
front (``CHEST_Z = 0.10``), the end target 0.23 m further (paper V-A). With α the shoulder
flexion (0: upper arm hanging down) and φ the elbow flexion (0: straight)::

    elbow = shoulder + L1·u(α),   hand = elbow + L2·u(α + φ),   u(β) = (−cos β, sin β) in (y, z)

Synergy. ``dφ/dt = −θ·dα/dt`` (shoulder flexion drives elbow extension,
``dq_p/dt = θ·dq_r/dt``), so ``φ = φ0 − θ(α − α0)``, stopped at full extension φ = 0. The
posture (α0, φ0) puts the hand on the start target.

One reach. The person holds an internal estimate θ_int of the synergy. With the synergy the
hand has one degree of freedom left, and for most θ its path passes beside the end target.
The person plans the shoulder amplitude Δα that brings the hand, with θ_int, nearest the
target, and makes up the predicted miss m with a shoulder-girdle translation c = m (capped at
``max_compensation_m``): the compensation the paper saw (shoulder protraction), slow and
imprecise. Both follow one minimum-jerk profile ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` of duration
``T = max(T_min, 1.875·Δα/ω_pref) + |c|/v_c`` after a reaction time. Motor noise grows with
speed: the executed amplitude is off by ``N(0, (σ_α + c_ω·ω_peak)²)`` rad (ω_peak = 1.875·Δα/T),
and the compensation by ``N(0, (k_c·|c|)²)`` per axis. The hand's sensitivity to the shoulder
error grows with θ (the forearm turns at (1 − θ)·dα/dt): a large θ reaches further and faster
with less shoulder motion but is harder to control; a θ far from the arm's geometric synergy
needs costly compensation. Hence an interior optimum that depends on the person (segment
lengths, speed, noise). After the reach ``θ_int ← θ_int + η·(θ − θ_int)``; the planned
compensation is for θ_int, so a change of θ costs a few reaches of accuracy.

Result: end error (cm) from the end target, reach time (s) = reaction + T, the paper's score,
and a 90 Hz trajectory. A reach whose hand ends more than 5 cm from the target is not
complete: the person would still be correcting at 3 s, so it is reported as discarded (over
the time limit), not scored, and the protocol repeats it.
"""

import dataclasses
from typing import Any, Self

import numpy as np

from personalizer import task

SIDE_X = 0.18
SHOULDER_Y, SHOULDER_Z = 1.20, 0.00
SHOULDER = np.array([SIDE_X, SHOULDER_Y, SHOULDER_Z])
CHEST_Y, CHEST_Z = 1.10, 0.10
START_TARGET = np.array([SIDE_X, CHEST_Y, CHEST_Z + 0.20])
END_TARGET = np.array([SIDE_X, CHEST_Y, CHEST_Z + 0.43])
COMPLETION_RADIUS_M = 0.05
SAMPLE_HZ = 90.0
_PLAN_GRID = np.linspace(0.0, 1.6, 401)  # shoulder amplitudes (rad) the planner considers


@dataclasses.dataclass(frozen=True)
class Arm:
    """One person with a transhumeral prosthesis: body, motor noise and learning."""

    upper_arm_m: float = 0.30
    """L1: shoulder to elbow (the residual limb)."""
    forearm_m: float = 0.36
    """L2: elbow to hand centre (the prosthesis)."""
    shoulder_speed: float = 1.6
    """ω_pref, rad/s: preferred peak shoulder velocity."""
    min_duration_s: float = 0.35
    """T_min: the fastest shoulder movement the person makes."""
    reaction_s: float = 0.30
    """Time from the go signal to movement onset."""
    angle_noise: float = 0.006
    """σ_α, rad: shoulder amplitude error at rest speed."""
    speed_noise: float = 0.004
    """c_ω, rad per rad/s: growth of that error with peak shoulder velocity."""
    compensation_speed: float = 0.10
    """v_c, m/s: how fast the shoulder girdle makes up a miss."""
    compensation_noise: float = 0.05
    """k_c: error of the compensation per metre of it."""
    max_compensation_m: float = 0.10
    """The largest shoulder translation the person makes."""
    learning_rate: float = 0.4
    """η: share of the gap to the true θ the internal estimate closes per reach."""

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Self:
        return cls(**d)


@dataclasses.dataclass(frozen=True)
class Reach:
    """One reach's outcome."""

    theta: float
    end_error_cm: float
    reach_time_s: float
    discarded: bool
    """Not complete within the 3 s limit: not scored, to be repeated."""
    score: float | None
    trajectory: dict[str, list] | None = None
    """At 90 Hz: ``t`` (s), ``shoulder`` and ``elbow`` angles (rad), ``shoulder_position`` and
    ``hand`` ([x, y, z] m, world frame)."""


def _unit(beta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return -np.cos(beta), np.sin(beta)


def _world(y: np.ndarray, z: np.ndarray) -> np.ndarray:
    return np.stack([np.full_like(y, SIDE_X), y, z], axis=-1)


def elbow_position(arm: Arm, alpha: np.ndarray) -> np.ndarray:
    """Forward kinematics: the elbow's world position (..., 3) for shoulder flexion α."""
    uy, uz = _unit(alpha)
    return _world(SHOULDER_Y + arm.upper_arm_m * uy, SHOULDER_Z + arm.upper_arm_m * uz)


def hand_position(arm: Arm, alpha: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Forward kinematics: the hand's world position (..., 3) for shoulder α and elbow φ."""
    uy, uz = _unit(alpha)
    fy, fz = _unit(alpha + phi)
    return _world(
        SHOULDER_Y + arm.upper_arm_m * uy + arm.forearm_m * fy,
        SHOULDER_Z + arm.upper_arm_m * uz + arm.forearm_m * fz,
    )


def start_posture(arm: Arm) -> tuple[float, float]:
    """(α0, φ0) with the hand on the start target, elbow flexed (inverse kinematics)."""
    dy, dz = START_TARGET[1] - SHOULDER_Y, START_TARGET[2] - SHOULDER_Z
    l1, l2 = arm.upper_arm_m, arm.forearm_m
    cos_phi = (dy * dy + dz * dz - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    phi = float(np.arccos(np.clip(cos_phi, -1.0, 1.0)))
    alpha = np.arctan2(dz, -dy) - np.arctan2(l2 * np.sin(phi), l1 + l2 * np.cos(phi))
    return float(alpha), phi


def elbow_angle(phi0: float, theta: float, shoulder_travel: np.ndarray) -> np.ndarray:
    """φ after the shoulder has flexed by `shoulder_travel`: the synergy, to full extension."""
    return np.maximum(phi0 - theta * shoulder_travel, 0.0)


def plan_amplitude(arm: Arm, theta_internal: float) -> float:
    """The shoulder amplitude that, with synergy `theta_internal`, ends nearest the target."""
    alpha0, phi0 = start_posture(arm)
    hands = hand_position(arm, alpha0 + _PLAN_GRID, elbow_angle(phi0, theta_internal, _PLAN_GRID))
    return float(_PLAN_GRID[np.argmin(np.linalg.norm(hands - END_TARGET, axis=-1))])


def minimum_jerk(tau: np.ndarray) -> np.ndarray:
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


class KinematicPatient:
    """A simulated person reaching with the prosthesis (module doc); seeded, resumable."""

    def __init__(self, arm: Arm | None = None, seed: int | None = None) -> None:
        self.arm = arm or Arm()
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self.theta_internal: float | None = None
        """The person's estimate of the synergy; None until the first reach."""

    def reach(self, theta: float, trajectory: bool = False) -> Reach:
        """One reach at synergy `theta`; `trajectory` adds the 90 Hz samples."""
        arm, rng = self.arm, self._rng
        if self.theta_internal is None:  # arrives practised at the first synergy
            self.theta_internal = theta
        alpha0, phi0 = start_posture(arm)
        planned = plan_amplitude(arm, self.theta_internal)
        predicted = hand_position(
            arm, alpha0 + planned, elbow_angle(phi0, self.theta_internal, planned)
        )
        compensation = END_TARGET - predicted
        reach_m = np.linalg.norm(compensation)
        compensation *= min(1.0, arm.max_compensation_m / max(reach_m, 1e-12))
        size = float(np.linalg.norm(compensation))
        duration = (
            max(arm.min_duration_s, 1.875 * planned / arm.shoulder_speed)
            + size / arm.compensation_speed
        )
        peak_speed = 1.875 * planned / duration
        executed = planned + rng.normal(0.0, arm.angle_noise + arm.speed_noise * peak_speed)
        compensation[1:] += rng.normal(0.0, arm.compensation_noise * size, 2)
        end = hand_position(arm, alpha0 + executed, elbow_angle(phi0, theta, executed))
        error_m = float(np.linalg.norm(end + compensation - END_TARGET))
        reach_time = arm.reaction_s + duration
        self.theta_internal += arm.learning_rate * (theta - self.theta_internal)

        discarded = error_m > COMPLETION_RADIUS_M or reach_time > task.REACH_TIME_MAX_S
        samples = None
        if trajectory:
            t = np.arange(0.0, reach_time + 0.5 / SAMPLE_HZ, 1.0 / SAMPLE_HZ)
            progress = minimum_jerk((t - arm.reaction_s) / duration)
            shoulder = alpha0 + executed * progress
            elbow = elbow_angle(phi0, theta, executed * progress)
            girdle = np.outer(progress, compensation)
            samples = {
                "t": t.tolist(),
                "shoulder": shoulder.tolist(),
                "elbow": elbow.tolist(),
                "shoulder_position": (SHOULDER + girdle).tolist(),
                "hand": (hand_position(arm, shoulder, elbow) + girdle).tolist(),
            }
        return Reach(
            theta=theta,
            end_error_cm=100 * error_m,
            reach_time_s=reach_time,
            discarded=discarded,
            score=None if discarded else task.score(100 * error_m, reach_time),
            trajectory=samples,
        )

    def mean_score(self, theta: float, reaches: int = 400, seed: int = 0) -> float:
        """The adapted person's mean score at `theta` (discarded reaches count as 0)."""
        person = KinematicPatient(self.arm, seed)
        person.theta_internal = theta
        scores = [person.reach(theta).score for _ in range(reaches)]
        return float(np.mean([0.0 if s is None else s for s in scores]))

    @property
    def state(self) -> dict[str, Any]:
        return {
            "kind": "kinematic-patient",
            "arm": dataclasses.asdict(self.arm),
            "seed": self.seed,
            "theta_internal": self.theta_internal,
            "rng": self._rng.bit_generator.state,
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> Self:
        patient = cls(Arm.from_dict(state["arm"]), state["seed"])
        patient.theta_internal = state["theta_internal"]
        patient._rng.bit_generator.state = state["rng"]
        return patient

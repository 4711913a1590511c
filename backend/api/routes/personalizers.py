"""The personalizers a session can use, with their default settings, for the new-session form.

Read from `personalizer.TUNINGS`, so a tuning added there shows up here with no other change.
``theta_0``, ``theta_min``, ``theta_max`` and ``max_step`` are not listed: a session sets them
(its ``start_theta`` and safe range, whose limits `GET /api/safe-range` gives).
"""

import dataclasses
import math
import types
import typing
from typing import Literal

from fastapi import APIRouter
from pydantic import BaseModel

import personalizer
from backend.api.deps import ClinicianDep
from backend.api.responses import SIGNED_IN
from personalizer import base, registry, task

router = APIRouter(prefix="/api", tags=["personalizers"], responses=SIGNED_IN)

NOT_A_SETTING = frozenset({"theta_0", *base.RANGE_FIELDS})
"""Set by the session (its start θ, safe range and step), not among a tuning's settings."""


Kind = Literal["number", "integer", "numbers", "other"]


class SettingOut(BaseModel):
    name: str
    default: bool | int | float | str | list[float] | None
    kind: Kind
    """``numbers``: a fixed-length list of numbers; ``other``: anything else (shown as is)."""
    nullable: bool
    """May be ``null`` (for example ``step_limit``: no limit)."""
    minimum: float | None
    maximum: float | None
    """The value's bounds (each entry's, for ``numbers``), inclusive; a session is refused a
    value outside them (null: no bound, or not a number)."""


class PersonalizerOut(BaseModel):
    name: str
    label: str
    """What a clinician reads: a human name."""
    description: str
    """What it does, in one line."""
    algorithm: str
    """The algorithm behind the tuning (``grey-box``, ``black-box``)."""
    default: bool
    """The product's default: what a session gets when it names none."""
    settings: list[SettingOut]


def _kind(annotation: object) -> tuple[Kind, bool]:
    args = typing.get_args(annotation)
    nullable = isinstance(annotation, types.UnionType) and type(None) in args
    if nullable:
        annotation = next(a for a in args if a is not type(None))
    if typing.get_origin(annotation) is tuple:
        return "numbers", nullable
    kinds: dict[object, Kind] = {int: "integer", float: "number"}
    return kinds.get(annotation, "other"), nullable


def describe(name: str) -> PersonalizerOut:
    algorithm, settings = personalizer.TUNINGS[name]
    hints = typing.get_type_hints(type(settings))
    bounds = base.setting_bounds(type(settings))
    rows = []
    for field in dataclasses.fields(settings):
        if field.name in NOT_A_SETTING:
            continue
        kind, nullable = _kind(hints[field.name])
        value = getattr(settings, field.name)
        low, high = bounds.get(field.name, (None, None))
        rows.append(
            SettingOut(
                name=field.name,
                default=list(value) if isinstance(value, tuple) else value,
                kind=kind,
                nullable=nullable,
                minimum=low,
                maximum=high if high is not None and math.isfinite(high) else None,
            )
        )
    label, description = registry.PLAIN_WORDS[name]
    return PersonalizerOut(
        name=name,
        label=label,
        description=description,
        algorithm=algorithm.kind,
        default=name == registry.DEFAULT,
        settings=rows,
    )


class SafeRangeLimits(BaseModel):
    """What a session's safe range and step may be, and what they are by default."""

    theta_min: float
    theta_max: float
    """The default range."""
    max_step: float
    """The default step."""
    hard_theta_min: float
    hard_theta_max: float
    """The hard limits no session's range may pass."""
    hard_max_step: float
    """The largest step any session may allow."""


@router.get("/safe-range")
def safe_range_limits(clinician: ClinicianDep) -> SafeRangeLimits:
    """The limits of a session's `theta_min`, `theta_max` and `max_step`, and their defaults."""
    return SafeRangeLimits(
        theta_min=task.THETA_MIN,
        theta_max=task.THETA_MAX,
        max_step=task.MAX_STEP,
        hard_theta_min=task.THETA_HARD_MIN,
        hard_theta_max=task.THETA_HARD_MAX,
        hard_max_step=task.HARD_MAX_STEP,
    )


@router.get("/personalizers")
def list_personalizers(clinician: ClinicianDep) -> list[PersonalizerOut]:
    """Every named personalizer and its default settings, the product's default first."""
    names = sorted(personalizer.TUNINGS, key=lambda n: n != registry.DEFAULT)
    return [describe(name) for name in names]

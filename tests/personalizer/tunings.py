"""The registered tunings' numeric settings, read from their settings classes: what the
setting-bounds tests of the personalizer and of the API both walk through."""

import dataclasses
import typing

import personalizer
from personalizer import base

TUNINGS = sorted(personalizer.TUNINGS)


def fields(name: str) -> list[tuple[str, object, tuple[float, float]]]:
    """(setting, default, bounds) of every numeric setting of tuning `name` (each has
    bounds: a settings class that leaves one out fails on its own defaults)."""
    _, settings = personalizer.TUNINGS[name]
    bounds = base.setting_bounds(type(settings))
    hints = typing.get_type_hints(type(settings))
    return [
        (f.name, getattr(settings, f.name), bounds[f.name])
        for f in dataclasses.fields(settings)
        if base.takes_numbers(hints[f.name])
    ]


def numeric_kind(name: str, setting: str) -> type | None:
    """int or float for a setting that is a number, or a list of them; None otherwise."""
    _, settings = personalizer.TUNINGS[name]
    annotation = typing.get_type_hints(type(settings))[setting]
    found = {a for a in (annotation, *typing.get_args(annotation)) if a in (int, float)}
    return found.pop() if found else None


def shaped(default: object, value: float) -> object:
    """`value` in the shape of the setting (every entry of a list setting)."""
    return tuple(value for _ in default) if isinstance(default, tuple) else value

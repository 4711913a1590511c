"""Every registered personalizer's settings: strictly typed and bounded, and every value its
bounds admit gives a personalizer that runs (generated from the registry, so a new tuning or a
new setting is covered with no change here)."""

import json
import math

import numpy as np
import pytest

import personalizer
from tests.personalizer.tunings import TUNINGS, fields, numeric_kind, shaped

REACHES = 24
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")


def runs_safely(name: str, **overrides: object) -> None:
    """Created (or refused with ValueError), then REACHES reaches, each resumed from its
    JSON state as the server does, every θ finite and inside the safe range."""
    try:
        p = personalizer.create(name, **overrides)
    except ValueError:
        return  # refused at creation: a 422, never a 500 at a later reach
    rng = np.random.default_rng(7)
    for _ in range(REACHES):
        p = personalizer.from_state(json.loads(json.dumps(p.state)))
        theta = p.theta
        assert math.isfinite(theta), overrides
        assert p.settings.theta_min <= theta <= p.settings.theta_max, overrides
        p.update(100 + 60 * (theta - 1.5) ** 2 + rng.normal(0, 3))


@pytest.mark.parametrize("name", TUNINGS)
def test_every_setting_has_bounds_its_default_respects(name):
    for setting, default, (low, high) in fields(name):
        assert low <= high, setting
        for entry in default if isinstance(default, tuple) else (default,):
            assert entry is None or low <= entry <= high, (setting, entry)


@pytest.mark.parametrize("name", TUNINGS)
def test_a_bool_is_not_a_number_and_an_integer_refuses_a_float(name):
    for setting, default, _ in fields(name):
        kind = numeric_kind(name, setting)
        if kind is None:
            continue
        for wrong in (True, False):
            with pytest.raises(ValueError, match=setting):
                personalizer.create(name, **{setting: shaped(default, wrong)})
        if kind is int:
            with pytest.raises(ValueError, match="an integer"):
                personalizer.create(name, **{setting: float(default)})


@pytest.mark.parametrize("name", TUNINGS)
def test_values_beyond_the_bounds_are_refused(name):
    for setting, default, (low, high) in fields(name):
        if numeric_kind(name, setting) is None:
            continue
        step = 1 if numeric_kind(name, setting) is int else max(abs(low), abs(high), 1) * 1e-3
        for outside in (low - step, high + step):
            if math.isfinite(outside):
                with pytest.raises(ValueError, match=setting):
                    personalizer.create(name, **{setting: shaped(default, outside)})


@pytest.mark.parametrize("name", TUNINGS)
def test_each_setting_at_either_bound_runs_or_is_refused_at_creation(name):
    for setting, default, (low, high) in fields(name):
        kind = numeric_kind(name, setting)
        if kind is None:
            continue
        for value in (low, high):
            if math.isfinite(value):
                runs_safely(name, **{setting: shaped(default, kind(value))})


@pytest.mark.parametrize("name", TUNINGS)
def test_random_settings_within_the_bounds_run_or_are_refused_at_creation(name):
    rng = np.random.default_rng(sum(map(ord, name)))
    for _ in range(6):
        overrides = {}
        for setting, default, (low, high) in fields(name):
            kind = numeric_kind(name, setting)
            if kind is None or setting == "theta_0":
                continue
            high = high if math.isfinite(high) else 10 * max(default or 1, 1)
            value = rng.uniform(low, high)
            overrides[setting] = shaped(default, round(value) if kind is int else value)
        runs_safely(name, **overrides)

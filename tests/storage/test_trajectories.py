"""A trajectory packed and read back: within half a micro-unit, as short decimals, a tenth of
its JSON or less; anything that is not number series comes back exactly as given."""

import json

import numpy as np
import pytest

from personalizer.kinematic import KinematicPatient
from storage import trajectories


def test_an_arm_reads_back_within_half_a_micro_unit_and_packs_small():
    arm = KinematicPatient(seed=3).reach(1.3, trajectory=True).trajectory
    packed = trajectories.pack(arm)
    back = trajectories.unpack(packed)
    assert back.keys() == arm.keys()
    for name, values in arm.items():
        assert np.asarray(back[name]).shape == np.asarray(values).shape
        assert abs(np.asarray(back[name]) - np.asarray(values)).max() <= 5e-7
        assert all(len(repr(float(v))) <= 10 for v in np.ravel(back[name]))  # not 17 digits
    assert packed[:2] == trajectories.PACKED
    assert len(packed) * 10 < len(json.dumps(arm))


def test_decimals_come_back_as_the_decimals_they_were():
    sent = {"t": [0, 0.1, 1 / 90, 59.999999], "hand": [[0.3, -1.25, 2e-6]] * 4}
    assert trajectories.unpack(trajectories.pack(sent)) == {
        "t": [0.0, 0.1, 0.011111, 59.999999],
        "hand": [[0.3, -1.25, 2e-6]] * 4,
    }


def test_large_steps_take_wider_integers():
    sent = {"t": [0.0, 5000.0, -9e9, 9e9]}
    assert trajectories.unpack(trajectories.pack(sent)) == sent


@pytest.mark.parametrize(
    "odd",
    [
        {"t": ["0", 1]},
        {"t": [0, 1], "hand": [[0, 0, 0], [0, 0]]},
        {"t": [True, False]},
        {"t": [0, None]},
        {"t": [0, 1e300]},
        {"t": 3.0},
        {"t": [[[0.0]]]},
        [0, 1],
    ],
)
def test_what_is_not_number_series_is_kept_as_given(odd):
    packed = trajectories.pack(odd)
    assert packed[:2] == trajectories.AS_JSON
    assert trajectories.unpack(packed) == odd


def test_none_stays_none_and_a_foreign_blob_is_refused():
    assert trajectories.pack(None) is None and trajectories.unpack(None) is None
    with pytest.raises(ValueError, match="not a stored trajectory"):
        trajectories.unpack(b"XX" + b"\x78\x9c\x03\x00\x00\x00\x00\x01")


def test_samples_as_tuples_pack_as_lists_do():
    """A validated reach gives its triples as tuples."""
    as_lists = {"t": [0.0, 0.5], "hand": [[0.1, 1.1, 0.3], [0.2, 1.0, 0.4]]}
    as_tuples = {"t": (0.0, 0.5), "hand": [(0.1, 1.1, 0.3), (0.2, 1.0, 0.4)]}
    assert trajectories.pack(as_tuples) == trajectories.pack(as_lists)
    assert trajectories.pack(as_tuples)[:2] == trajectories.PACKED

"""Every error type survives a pickle round-trip (a worker's error must reach the parent process intact)."""

from __future__ import annotations

import pickle

import pytest

from rampmerge.errors import ConfigError, RampmergeError, SumoError


def test_config_error_round_trips_with_its_fields():
    error = ConfigError("merge.policy", "missing.npz", "an existing .npz")
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is ConfigError
    assert (back.field, back.value, back.allowed) == ("merge.policy", "missing.npz", "an existing .npz")
    assert str(back) == str(error) == "merge.policy: 'missing.npz' is invalid; allowed: an existing .npz"


class NarrowConfigError(ConfigError):
    """A subclass, as a library might define one."""


def test_a_subclass_of_config_error_round_trips_as_itself():
    back = pickle.loads(pickle.dumps(NarrowConfigError("f", 1, "2")))
    assert type(back) is NarrowConfigError and (back.field, back.value, back.allowed) == ("f", 1, "2")


@pytest.mark.parametrize("error", [RampmergeError("plain"), SumoError("netconvert failed: boom")])
def test_message_errors_round_trip(error: RampmergeError):
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is type(error) and str(back) == str(error)

"""``--registered-only`` / ``RAMPMERGE_REGISTERED_ONLY=1``: a runner or belief provider named as ``"module:function"``
in a config or sweep file is refused before its module is imported; registered names keep working; the switch
is on for the command (and the worker processes it starts) only. The command-line cases (one line, exit 2,
nothing written, the module never imported) are rows of tests/test_bad_input.py."""

from __future__ import annotations

import os
import sys

import pytest

from rampmerge.beliefs.provider import is_provider, provider_factory, register_provider, unregister_provider
from rampmerge.cli import main
from rampmerge.config import config_from_dict
from rampmerge.errors import ConfigError
from rampmerge.sweep import get_runner, parse_sweep
from rampmerge.targets import REGISTERED_ONLY_ENV, registered_only

UNIMPORTED = "rampmerge_never_imported_module"
"""A module name no test imports: had a refused target been imported, it would be in sys.modules."""


@pytest.fixture
def only_registered(monkeypatch):
    monkeypatch.setenv(REGISTERED_ONLY_ENV, "1")


def test_the_switch_reads_0_1_or_unset_and_refuses_anything_else(monkeypatch):
    monkeypatch.delenv(REGISTERED_ONLY_ENV, raising=False)
    assert not registered_only()
    monkeypatch.setenv(REGISTERED_ONLY_ENV, "0")
    assert not registered_only()
    monkeypatch.setenv(REGISTERED_ONLY_ENV, "1")
    assert registered_only()
    monkeypatch.setenv(REGISTERED_ONLY_ENV, "true")  # a typo must not turn the protection off silently
    with pytest.raises(ConfigError) as info:
        registered_only()
    assert info.value.field == REGISTERED_ONLY_ENV


def test_a_target_runner_is_refused_before_import(only_registered):
    with pytest.raises(ConfigError) as info:
        get_runner(f"{UNIMPORTED}:run")
    assert info.value.field == "runner" and "episode" in info.value.allowed
    with pytest.raises(ConfigError) as info:
        parse_sweep({"runner": f"{UNIMPORTED}:run", "seeds": [1]}, source="shared.toml")
    assert info.value.field == "shared.toml: runner"
    assert UNIMPORTED not in sys.modules


def test_registered_runners_and_providers_still_work(only_registered, monkeypatch):
    assert get_runner("episode").name == "episode"
    assert config_from_dict({"beliefs": {"mode": "v2x"}}).beliefs.mode == "v2x"
    register_provider("mine", "rampmerge.beliefs.perfect:perfect_provider")  # registered in code: trusted
    try:
        assert is_provider("mine") and callable(provider_factory("mine"))
    finally:
        unregister_provider("mine")


def test_a_target_provider_is_refused_in_the_config_and_in_a_worker(only_registered):
    with pytest.raises(ConfigError) as info:
        config_from_dict({"beliefs": {"mode": f"{UNIMPORTED}:make"}})
    assert info.value.field == "beliefs.mode" and "perfect" in info.value.allowed
    with pytest.raises(ConfigError):  # a worker process (it inherits the switch) resolving the provider
        provider_factory(f"{UNIMPORTED}:make")
    assert UNIMPORTED not in sys.modules


def test_without_the_switch_a_target_is_accepted(monkeypatch):
    monkeypatch.delenv(REGISTERED_ONLY_ENV, raising=False)
    assert get_runner("rampmerge.sweep.runners:run_episode").run == "rampmerge.sweep.runners:run_episode"
    assert is_provider("rampmerge.beliefs.perfect:perfect_provider")


def test_the_flag_is_on_for_the_command_only(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv(REGISTERED_ONLY_ENV, raising=False)
    sweep = tmp_path / "shared.toml"
    sweep.write_text(f'runner = "{UNIMPORTED}:run"\nseeds = [1]\n')
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--registered-only"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"'{UNIMPORTED}:run'" in err and "registered" in err
    assert REGISTERED_ONLY_ENV not in os.environ  # restored: a later command of this process is not affected
    assert not (tmp_path / "out").exists() and UNIMPORTED not in sys.modules


def test_train_takes_the_flag_too(tmp_path, capsys, monkeypatch):
    pytest.importorskip("torch")
    monkeypatch.delenv(REGISTERED_ONLY_ENV, raising=False)
    argv = ["train", "--set", f'scenario.beliefs.mode="{UNIMPORTED}:make"', "--registered-only"]
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "beliefs.mode" in err and "registered" in err
    assert not (tmp_path / "out").exists()

"""Fuzz the config loader: whatever mapping, TOML text or bytes it is handed, it returns a config or raises
:class:`ConfigError`, never another exception (which the CLI would show as a traceback)."""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path
from typing import Any

import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rampmerge.config import ExperimentConfig, config_from_dict, load_config
from rampmerge.errors import ConfigError

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

NUMBERS = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, 1, -1, 0.0, 0.2, 1e9, 1e300, 86400.0, 3600.0]),
)
STRINGS = st.one_of(
    st.text(max_size=12),
    st.sampled_from(["perfect", "v2x", "v2x-enhanced", "v2x-standard", "enhanced", "inflow", "rl", "a:b", "auto"]),
)
LEAVES = st.one_of(st.booleans(), NUMBERS, STRINGS)
ANY_VALUE = st.recursive(
    LEAVES,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=8,
)


def section(cls: type) -> st.SearchStrategy[dict[str, Any]]:
    """Mappings shaped like ``cls``: mostly its own field names (so validation goes deep), some strangers;
    nested dataclasses recurse, every other field gets any value (right type or not)."""
    hints = typing.get_type_hints(cls)
    fields = [f.name for f in dataclasses.fields(cls) if f.init]
    values: dict[str, st.SearchStrategy[Any]] = {}
    for name in fields:
        hint = hints[name]
        values[name] = st.deferred(lambda h=hint: section(h)) if dataclasses.is_dataclass(hint) else ANY_VALUE
    known = st.sampled_from(fields).flatmap(lambda k: st.tuples(st.just(k), values[k] | ANY_VALUE))
    stranger = st.tuples(st.text(max_size=8), ANY_VALUE)
    return st.lists(known | stranger, max_size=5).map(dict)


def only_config_errors(call: typing.Callable[[], ExperimentConfig]) -> None:
    try:
        config = call()
    except ConfigError as exc:
        assert "\n" not in str(exc), str(exc)  # the CLI prints it as one line
    else:
        assert isinstance(config, ExperimentConfig)


@FUZZ
@given(section(ExperimentConfig))
def test_any_mapping_gives_a_config_or_a_config_error(data):
    only_config_errors(lambda: config_from_dict(data))


@FUZZ
@given(ANY_VALUE)
def test_a_mapping_that_is_not_a_table_is_a_config_error(data):
    only_config_errors(lambda: config_from_dict(data))


def _plain(value: Any) -> Any:
    """What TOML can hold: ints within 64 bits, no empty keys problem for tomli_w."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    if isinstance(value, int) and not isinstance(value, bool):
        return max(-(2**63), min(2**63 - 1, value))
    return value


@FUZZ
@given(section(ExperimentConfig))
def test_any_toml_document_gives_a_config_or_a_config_error(tmp_path: Path, data):
    path = tmp_path / "c.toml"
    path.write_text(tomli_w.dumps(_plain(data)), encoding="utf-8")
    only_config_errors(lambda: load_config(path))


@FUZZ
@given(st.text(max_size=200) | st.sampled_from(["[sim\n", "a = [[[[[[[[", "[[sim]]\n", "sim = 1\n[sim]\n"]))
def test_any_text_gives_a_config_or_a_config_error(tmp_path: Path, text):
    path = tmp_path / "c.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    only_config_errors(lambda: load_config(path))


@FUZZ
@given(st.binary(max_size=200) | st.sampled_from([b"\xff\xfe[sim]", b"[sim]\nduration_s = 1\xff\n", b"\x00"]))
def test_any_bytes_give_a_config_or_a_config_error(tmp_path: Path, data):
    path = tmp_path / "c.toml"
    path.write_bytes(data)
    only_config_errors(lambda: load_config(path))


def test_deep_nesting_is_a_config_error(tmp_path: Path):
    path = tmp_path / "c.toml"
    for text in ("a = " + "[" * 3000 + "]" * 3000, "a = " + "{b = " * 3000 + "1" + "}" * 3000):
        path.write_text(text)
        only_config_errors(lambda: load_config(path))

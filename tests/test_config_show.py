"""``rampmerge config show`` prints the default config as commented TOML that loads back to the default."""

from __future__ import annotations

import dataclasses
import tomllib

from rampmerge.cli import main
from rampmerge.config import ExperimentConfig, load_config
from rampmerge.nets.geometry import RampGeometry
from rampmerge.report.config_show import default_config_toml, field_docs


def leaves(obj, prefix=""):
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            yield from leaves(value, f"{prefix}{f.name}.")
        else:
            yield prefix, f.name, value, field_docs(type(obj)).get(f.name)


def test_the_printed_text_loads_back_to_the_default(tmp_path, capsys):
    assert main(["config", "show"]) == 0
    text = capsys.readouterr().out
    path = tmp_path / "default.toml"
    path.write_text(text)
    assert load_config(path) == ExperimentConfig()
    assert text == default_config_toml()


def test_every_field_appears_with_its_docstring_as_a_comment():
    text = default_config_toml()
    data = tomllib.loads(text)
    lines = text.splitlines()
    for prefix, name, value, doc in leaves(ExperimentConfig()):
        assert doc, f"{prefix}{name} has no docstring"
        section = data
        for part in prefix.rstrip(".").split(".") if prefix else ():
            section = section[part]
        if value is None:
            assert f"# {name} = (unset)" in lines
        else:
            assert name in section, prefix + name
        first_doc_line = f"# {doc.splitlines()[0]}".rstrip()
        assert first_doc_line in lines, prefix + name


def test_comments_carry_units_and_the_papers_values():
    text = default_config_toml()
    assert "# L_a: length of the adjusting area, along each road, before P (paper: 200 m)." in text
    assert "adjusting_length_m = 200.0" in text
    assert "[v2x.mac]" in text and "[beliefs.sensor]" in text


def test_field_docs_reads_attribute_docstrings():
    docs = field_docs(RampGeometry)
    assert docs["merging_length_m"].startswith("L_m: length of the acceleration lane")

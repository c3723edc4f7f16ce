"""The embedded default config as commented TOML: every field with its value and its attribute docstring (units,
the paper's value) as ``#`` comments. The text loads back to the default (:func:`rampmerge.config.load_config`).

The docstrings are read from the source of each config dataclass with :mod:`ast` (Python keeps no attribute
docstrings at run time), so the comments are exactly what the code documents.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import textwrap
from functools import cache
from typing import Any

import tomli_w

from rampmerge.config import ExperimentConfig


@cache
def field_docs(cls: type) -> dict[str, str]:
    """``{field name: docstring}`` of a dataclass: the string literal right after each annotated field."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for stmt, following in zip(body, [*body[1:], None], strict=True):
        if not (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)):
            continue
        if (
            isinstance(following, ast.Expr)
            and isinstance(following.value, ast.Constant)
            and isinstance(following.value.value, str)
        ):
            docs[stmt.target.id] = inspect.cleandoc(following.value.value)
    return docs


def _comment(text: str) -> list[str]:
    return [f"# {line}".rstrip() for line in text.splitlines()]


def _plain(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def _section(obj: Any, name: str, doc: str) -> list[str]:
    """The lines of one table: its scalar fields first (TOML puts a table's keys before its sub-tables)."""
    docs = field_docs(type(obj))
    lines: list[str] = []
    if name:
        lines += ["", *_comment(doc or (inspect.getdoc(type(obj)) or "")), f"[{name}]"]
    tables = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            tables.append((f.name, value))
            continue
        lines += _comment(docs.get(f.name, ""))
        if value is None:  # TOML has no null: an unset optional field is shown commented out
            lines.append(f"# {f.name} = (unset)")
        else:
            lines.append(tomli_w.dumps({f.name: _plain(value)}).rstrip("\n"))
    for field_name, value in tables:
        lines += _section(value, f"{name}.{field_name}" if name else field_name, docs.get(field_name, ""))
    return lines


def default_config_toml() -> str:
    """The default :class:`~rampmerge.config.ExperimentConfig` as commented TOML."""
    header = [
        "# rampmerge's embedded default config (the paper's scenario): `rampmerge run` without --config uses it.",
        "# Copy this file, change what you need and pass it with --config; unknown keys are refused.",
    ]
    return "\n".join([*header, *_section(ExperimentConfig(), "", "")]) + "\n"

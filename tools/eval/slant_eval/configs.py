"""Mode configurations: a mode's TOML file with a few keys set on top."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string is a JSON string
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dump(tables: dict) -> str:
    """TOML text for {table: {key: scalar or list}} (the shape of slant's configuration)."""
    out = []
    for name, table in tables.items():
        if not isinstance(table, dict):
            raise TypeError(f"top-level key '{name}': slant's configuration has only tables")
        out.append(f"[{name}]")
        out += [f"{k} = {_value(v)}" for k, v in table.items()]
        out.append("")
    return "\n".join(out)


def with_overrides(mode_file: Path, overrides: dict, out: Path) -> Path:
    """Writes mode_file's settings with overrides ({table: {key: value}}) on top to out."""
    with open(mode_file, "rb") as f:
        tables = tomllib.load(f)
    for name, keys in overrides.items():
        tables.setdefault(name, {}).update(keys)
    out.write_text(f"# {mode_file.name} with {json.dumps(overrides)}\n" + dump(tables))
    return out

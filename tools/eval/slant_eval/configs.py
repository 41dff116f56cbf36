"""Mode configurations: a mode's TOML file with a few keys set on top; a scenario
with another seed."""

from __future__ import annotations

import json
import re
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


SIM_DEFAULT_SEED = 1  # slant-sim's seed where a scenario names none (scenarios/scenario.md)


def scenario_seed(scenario_toml: dict) -> int:
    return int(scenario_toml.get("seed", SIM_DEFAULT_SEED))


def with_seed(scenario_file: Path, seed: int, out: Path) -> Path:
    """Writes scenario_file to out with its top-level seed set to seed, every
    other line as it was (the same flight with other random draws)."""
    text = scenario_file.read_text()
    line = f"seed = {seed}"
    first_table = re.search(r"^\s*\[", text, re.M)
    head_end = first_table.start() if first_table else len(text)
    head, n = re.subn(r"^seed\s*=.*$", line, text[:head_end], count=1, flags=re.M)
    text = (head if n else line + "\n" + head) + text[head_end:]
    if tomllib.loads(text).get("seed") != seed:
        raise ValueError(f"{scenario_file}: could not set its seed to {seed}")
    out.write_text(text)
    return out

"""docs/configuration.md, generated from the config classes: every key of every scene.

    .venv/bin/python -m fsi_contact.config_reference > docs/configuration.md   (make docs)

Each key with its type, unit, default, allowed range and what it does, read from the
dataclasses of config.py and of each scene (the `spec` metadata), so the reference cannot
drift from what `validate` accepts; a test checks that every key `validate` prints is here.
"""

from __future__ import annotations

import dataclasses
import textwrap
import types
import typing
from typing import Any, Literal

from . import config
from .config_fields import number_text
from .scenes import SCENES

COMMON = ("contact", "time", "mesh", "output", "solver", "numerics")
SCENE_SECTIONS = ("geometry", "materials", "boundary")
WIDTH = 100


def _type(t: Any) -> str:
    origin, args = typing.get_origin(t), typing.get_args(t)
    if origin is Literal:
        return "one of " + ", ".join(str(a) for a in args)
    if origin in (types.UnionType, typing.Union):
        return " or ".join("null" if a is type(None) else _type(a) for a in args)
    if origin is dict:
        return "mapping"
    return {float: "number", int: "whole number", bool: "true/false", str: "text"}.get(
        t, getattr(t, "__name__", str(t)))


def _range(meta) -> str:
    bounds = (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))
    parts = [f"{sym} {number_text(meta[key])}" for key, sym in bounds
             if meta.get(key) is not None]
    return ", ".join(parts)


def _default(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, dict):
        return "{}" if not value else str(value)
    if isinstance(value, float):
        return number_text(value)
    return str(value)


def keys(cls: type, instance: Any, path: str) -> list[tuple[str, str]]:
    """(key path, one line of text) for every leaf key of a section."""
    out = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        key, value, t = f"{path}.{f.name}", getattr(instance, f.name), hints[f.name]
        if dataclasses.is_dataclass(value):
            out += keys(type(value), value, key)
            continue
        meta = f.metadata or {}
        facts = [_type(t)] + [x for x in (meta.get("unit"), f"default {_default(value)}",
                                          _range(meta)) if x]
        doc = meta.get("doc", "")
        out.append((key, f"`{key}` ({'; '.join(facts)})" + (f": {doc}" if doc else "")))
    return out


def _bullets(items: list[tuple[str, str]]) -> list[str]:
    return [textwrap.fill(text, WIDTH, initial_indent="- ", subsequent_indent="  ")
            for _, text in items]


def generate() -> str:
    base = config.load(raw={})
    lines = ["# Configuration reference", "", textwrap.fill(
        "Generated from the config classes (`make docs`; a test keeps it up to date). A case "
        "config is YAML with the sections below, every value in SI units; `fsi-contact "
        "validate CASE.yaml` prints a case with every key filled in, and `--set "
        "key.path=value` changes one on the command line. A key not listed is refused, "
        "with a did-you-mean.", WIDTH), "", *_bullets([("scene", (
            "`scene` (one of " + ", ".join(SCENES) + f"; default {config.Config.scene}): "
            "which scene, and so which `geometry`, `materials` and `boundary` keys there "
            "are (below, per scene)"))]), ""]
    for section in COMMON:
        value = getattr(base, section)
        lines += [f"## `{section}`", "", *_bullets(keys(type(value), value, section)), ""]
    lines += ["## Scenes", "", textwrap.fill(
        "`geometry` (lengths in m), `materials` (moduli in Pa, densities in kg/m^3, "
        "viscosities in Pa s) and `boundary` (load histories: `{kind, offset, amplitude, "
        "ramp_time}` in the unit of the load) depend on the scene.", WIDTH), ""]
    for name, scene in SCENES.items():
        cfg = config.load(raw={"scene": name})
        summary = (scene.__doc__ or "").strip().splitlines()[0] if scene.__doc__ else ""
        lines += [f"### `scene: {name}`", ""] + ([summary, ""] if summary else [])
        for section in SCENE_SECTIONS:
            value = getattr(cfg, section)
            items = keys(type(value), value, section)
            lines += _bullets(items) if items else [f"- `{section}`: none"]
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def printed_keys(cfg: config.Config) -> list[str]:
    """The key paths `validate` prints for a case (its YAML), leaves only (a mapping such
    as solver.petsc_options is one key)."""
    def walk(obj: Any, path: str) -> list[str]:
        out = []
        for f in dataclasses.fields(obj):
            value, key = getattr(obj, f.name), f"{path}.{f.name}" if path else f.name
            out += walk(value, key) if dataclasses.is_dataclass(value) else [key]
        return out
    return walk(cfg, "")


if __name__ == "__main__":
    print(generate(), end="")

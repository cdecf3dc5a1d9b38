"""docs/configuration.md lists every key `validate` prints, for every scene and shipped case,
and is what the config classes generate (so it cannot drift from what is accepted)."""

import pytest
import yaml

from fsi_contact import cli, config
from fsi_contact.config_reference import generate, printed_keys
from fsi_contact.scenes import SCENES

from .conftest import CONFIGS, ROOT

REFERENCE = ROOT / "docs" / "configuration.md"
CASES = [*(("scene", {"scene": name}) for name in SCENES),
         *(("config", path) for path in sorted(CONFIGS.glob("*.yaml")))]


def test_the_reference_is_generated_from_the_config_classes():
    assert REFERENCE.read_text() == generate(), "run `make docs`"


@pytest.mark.parametrize("kind, source", CASES,
                         ids=[f"{k}-{s['scene'] if k == 'scene' else s.stem}" for k, s in CASES])
def test_every_key_validate_prints_is_in_the_reference(kind, source, capsys):
    cfg = config.load(raw=source) if kind == "scene" else config.load(source)
    if kind == "config":                # the keys are read off validate's own output
        assert cli.main(["validate", str(source)]) == 0
        keys = leaves(yaml.safe_load(capsys.readouterr().out))
        assert keys == printed_keys(cfg)
    else:
        keys = printed_keys(cfg)
    text = REFERENCE.read_text()
    missing = [key for key in keys if f"`{key}`" not in text]
    assert not missing and len(keys) > 60, missing


def leaves(node, path=""):
    """Key paths of a YAML mapping down to its values (a mapping value left empty, as
    solver.petsc_options: {}, is a value)."""
    out = []
    for key, value in node.items():
        sub = f"{path}.{key}" if path else key
        nested = isinstance(value, dict) and value and sub != "solver.petsc_options"
        out += leaves(value, sub) if nested else [sub]
    return out

"""The JSON Schema of the format: well-formed, documented, and accepting every shipped spec."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import yaml
from spec_fixtures import SHIPPED_SPECS

from taskdsl.pipeline import json_schema
from taskdsl.spec.keys import KEYS


def walk_objects(schema):
    """Every sub-schema that declares object properties."""
    if isinstance(schema, dict):
        if "properties" in schema:
            yield schema
        for value in schema.values():
            yield from walk_objects(value)
    elif isinstance(schema, list):
        for value in schema:
            yield from walk_objects(value)


def test_schema_is_json_and_declares_its_dialect():
    schema = json_schema()
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert json.loads(json.dumps(schema)) == schema
    assert schema["type"] == "object" and set(schema["required"]) == {"taskdsl", "name", "tasks"}


def test_every_key_of_the_format_is_described():
    described = set()
    for obj in walk_objects(json_schema()):
        for key, prop in obj["properties"].items():
            if "description" in prop:
                assert prop["description"].strip()
                described.add(key)
    every_key = {key for section in KEYS.values() for key in section}
    assert every_key <= described


def test_schema_is_valid_draft_2020_12():
    jsonschema = pytest.importorskip("jsonschema")
    jsonschema.Draft202012Validator.check_schema(json_schema())


@pytest.mark.parametrize("path", SHIPPED_SPECS, ids=[p.name for p in SHIPPED_SPECS])
def test_shipped_spec_validates_against_schema(path):
    jsonschema = pytest.importorskip("jsonschema")
    jsonschema.validate(yaml.safe_load(path.read_text()), json_schema(), cls=jsonschema.Draft202012Validator)


@pytest.mark.parametrize(
    "document",
    [
        {"taskdsl": 1, "name": "t", "tasks": [{"name": "a", "type": "position", "frame": "tool", "target": "5 deg"}]},
        {"taskdsl": 1, "name": "t", "tasks": [{"name": "a", "type": "position", "target": 0}]},
        {"taskdsl": 1, "name": "t", "tasks": [{"name": "a", "type": "joint_position", "traget": 0}]},
        {"taskdsl": 2, "name": "t", "tasks": [{"name": "a", "type": "joint_position", "target": 0}]},
        {
            "taskdsl": 1,
            "name": "t",
            "limits": {"torque": "15 N"},
            "tasks": [{"name": "a", "type": "joint_torque", "target": 0}],
        },
    ],
    ids=["angle_for_position", "missing_frame", "unknown_key", "bad_version", "force_for_torque"],
)
def test_schema_rejects_malformed_documents(document):
    jsonschema = pytest.importorskip("jsonschema")
    validator = jsonschema.Draft202012Validator(json_schema())
    assert not validator.is_valid(document)


def test_cli_schema_prints_the_schema():
    result = subprocess.run([sys.executable, "-m", "taskdsl", "schema"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout) == json_schema()

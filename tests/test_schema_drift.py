"""The committed JSON Schema must match the pydantic models."""

from __future__ import annotations

import json

from sgpredict.schema_export import SCHEMA_FILE, json_schema


def test_committed_schema_matches_models():
    committed = json.loads(SCHEMA_FILE.read_text())
    assert committed == json_schema(), (
        "schemas/scene_graph.schema.json is out of date: run "
        "`sgpredict schema -o schemas/scene_graph.schema.json`"
    )


def test_schema_lists_vocabulary():
    schema = json_schema()
    room_label = schema["$defs"]["Room"]["properties"]["label"]
    assert "living_room" in room_label["enum"] and None in room_label["enum"]
    assert len(room_label["enum"]) == 18

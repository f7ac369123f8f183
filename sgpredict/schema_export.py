"""The JSON Schema of the scene-graph format, as committed in ``schemas/``."""

from __future__ import annotations

import json
from pathlib import Path

from .schema import FORMAT_VERSION, SceneGraph
from .vocab import OBJECT_LABELS, ROOM_LABELS

SCHEMA_FILE = Path(__file__).resolve().parent.parent / "schemas" / "scene_graph.schema.json"


def json_schema() -> dict:
    schema = SceneGraph.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = f"sgpredict.scene_graph/{FORMAT_VERSION}"
    defs = schema.get("$defs", {})
    # Labels are validated in code (with close-match hints); state them in the schema too.
    room_label = defs["Room"]["properties"]["label"]
    room_label.pop("anyOf", None)
    room_label["enum"] = [*ROOM_LABELS, None]
    defs["SceneObject"]["properties"]["label"] = {
        "title": "Label",
        "type": "string",
        "enum": list(OBJECT_LABELS),
    }
    return schema


def schema_text() -> str:
    return json.dumps(json_schema(), indent=2) + "\n"

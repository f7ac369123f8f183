"""Reading and writing scene graphs: the project's JSON format and importers/exporters."""

from .files import atomic_write_bytes, atomic_write_text, read_bytes
from .json import dump_scene, dumps_scene, iter_scene_files, load_scene, load_scenes, parse_scene

__all__ = [
    "atomic_write_bytes",
    "atomic_write_text",
    "read_bytes",
    "dump_scene",
    "dumps_scene",
    "iter_scene_files",
    "load_scene",
    "load_scenes",
    "parse_scene",
]

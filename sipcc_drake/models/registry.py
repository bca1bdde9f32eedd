"""The registry of built-in robot and object models, and the file checks their loaders share.

Built-in models live in the repository's models/ directory (found relative to this file, so
it works for an editable install); set $SIPCC_DRAKE_MODELS to use another directory. A model
is named by its registry name or by a file path with an accepted suffix.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

from sipcc_drake.errors import ModelError

#: Built-in robots: name -> description path relative to the models directory.
ROBOTS: dict[str, str] = {
    "gripper": "gripper/gripper.urdf",
    "humanoid": "humanoid/humanoid.urdf",
}

#: Built-in objects: name -> JSON sidecar {mass, com, friction, mesh, description} (relative).
OBJECTS: dict[str, str] = {
    "sphere": "objects/sphere.json",
    "wineglass": "objects/wineglass.json",
    "bowl": "objects/bowl.json",
    "big_sphere": "objects/big_sphere.json",
    "box": "objects/box.json",
}

ROBOT_SUFFIXES = (".urdf", ".sdf")
OBJECT_DESCRIPTION_SUFFIXES = (".sdf", ".urdf", ".json")
MESH_SUFFIXES = (".obj", ".stl", ".ply")


def models_dir() -> Path:
    """The directory of built-in models: $SIPCC_DRAKE_MODELS, else the repository's models/."""
    env = os.environ.get("SIPCC_DRAKE_MODELS")
    return Path(env) if env else Path(__file__).resolve().parents[2] / "models"


def require_file(path: Path, what: str, error: type[ModelError] = ModelError) -> Path:
    """The path, if it is a file; else ``error`` naming ``what`` ("mesh", "robot description")."""
    if not path.is_file():
        raise error(f"{what} file {str(path)!r} does not exist (or is not a file)")
    return path


def parse_xml(path: Path) -> ET.Element:
    """The root element of the XML description at path; ModelError if it is not well-formed."""
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ModelError(f"description {str(path)!r} is not well-formed XML: {e}") from e


def local_tag(tag: str) -> str:
    """Tag name without an XML namespace ('{http://drake.mit.edu}mimic' -> 'mimic')."""
    return tag.rsplit("}", 1)[-1]


def unknown_name(kind: str, name: str, registry: dict[str, str], suffixes: tuple[str, ...]) -> ModelError:
    """The error for a name that is neither in registry nor a path with a suffix."""
    return ModelError(f"unknown {kind} model name {name!r}: valid names are {', '.join(sorted(registry))}, "
                      f"or a path to a file ending in {', '.join(suffixes)}")


def locate_model(kind: str, what: str, text: str, registry: dict[str, str],
                 suffixes: tuple[str, ...]) -> tuple[Path, str]:
    """(path, name) of a built-in name or a file path with an accepted suffix; ModelError otherwise."""
    if text in registry:
        return models_dir() / registry[text], text
    path = Path(text)
    if path.suffix == "":
        raise unknown_name(kind, text, registry, suffixes)
    if path.suffix.lower() not in suffixes:
        raise ModelError(f"{what} {text!r} has unsupported suffix {path.suffix!r}; "
                         f"accepted: {', '.join(suffixes)}")
    return path, path.stem

"""The grasp sidecar, ``<robot>.grasp.json`` beside a robot's description.

It carries the grasp-side facts a URDF or SDFormat file cannot: palm, named starts, contact
links, resolutions and robot-specific solver settings. A hand description (docs/hand.md) stands
for the same fields, so both reach the case resolution as one dict of sidecar fields.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from sipcc_drake.errors import InputError, ModelError
from sipcc_drake.grasp.starts import StartSettings
from sipcc_drake.json_file import json_type, read_json_file
from sipcc_drake.models.hand_description import HandDescription


def grasp_sidecar_path(description_path: Path) -> Path:
    """``<robot>.grasp.json`` beside the robot's description."""
    description_path = Path(description_path)
    return description_path.with_name(description_path.stem + ".grasp.json")


def read_sidecar(path: Path) -> dict:
    """The grasp sidecar's fields ({} when the robot has none)."""
    if not path.is_file():
        return {}
    data = read_json_file(path, "grasp sidecar", ModelError)
    if not isinstance(data, dict):
        raise ModelError(f"grasp sidecar {path}: expected a JSON object, got {json_type(data)}")
    return data


#: Sidecar keys read under an older name too (sidecars written before the names were unified).
SIDECAR_OLD_NAMES = {"cloud_res": "cloud_spacing", "sdf_res": "sdf_resolution"}


def sidecar_value(defaults: dict, key: str, path: Path, default):
    """The sidecar's ``key`` (or its older name, see SIDECAR_OLD_NAMES), else ``default``.

    ModelError naming the file when both names are given with different values.
    """
    old = SIDECAR_OLD_NAMES.get(key)
    if old in defaults and key in defaults and defaults[old] != defaults[key]:
        raise ModelError(f"grasp sidecar {str(path)!r} gives {key} = {defaults[key]!r} and its older "
                         f"name {old} = {defaults[old]!r}: keep {key} only")
    return defaults.get(key, defaults.get(old, default))


def hand_defaults(hand: HandDescription) -> dict:
    """The grasp-sidecar fields a hand description stands for (contact links, standoffs)."""
    out: dict = {}
    if hand.collision_link_names is not None:
        out["contact_links"] = list(hand.collision_link_names)
    if hand.clear_link_names:
        out["clear_links"] = list(hand.clear_link_names)
    for key in ("standoff", "far_extra_standoff"):
        if getattr(hand, key) is not None:
            out[key] = getattr(hand, key)
    return out


def sidecar_standoff(defaults: dict) -> float:
    """The palm-to-object gap of a computed start, m: the sidecar's ``standoff``, else StartSettings'."""
    return float(defaults.get("standoff", StartSettings.standoff))


def apply_overrides(settings, overrides: dict, where: str):
    """A copy of the frozen settings dataclass with ``overrides`` replaced, nested by field name.

    overrides: {field: value}, where a dataclass-valued field takes a dict of its own fields,
    e.g. ``{"termination": {"penetration_tolerance": 5e-4}, "mpcc": {"major_step_limit": 0.05}}``
    (the grasp sidecar's ``solver_overrides``: robot-specific tuning without touching the
    defaults of other robots). Values go through the dataclasses' own checks; an unknown
    field raises ModelError naming it and listing the known ones.
    """
    if not isinstance(overrides, dict):
        raise ModelError(f"{where}: expected a JSON object of settings fields, got {overrides!r}")
    fields = {f.name: f for f in dataclasses.fields(settings)}
    changes = {}
    for name, value in overrides.items():
        if name not in fields:
            raise ModelError(f"{where}: unknown field {name!r}; known: {sorted(fields)}")
        current = getattr(settings, name)
        if dataclasses.is_dataclass(current):
            changes[name] = apply_overrides(current, value, f"{where}.{name}")
        else:
            changes[name] = value
    try:
        return dataclasses.replace(settings, **changes)
    except (InputError, TypeError, ValueError) as e:
        raise ModelError(f"{where}: {e}") from e

"""A hand description: where a robot hand's palm is, which links touch, how it opens (docs/hand.md).

A JSON file a user writes in a minute for a hand of any URDF (``sipcc-grasp --hand FILE``). It
names frames and links of the robot's own description, so the URDF is used as it comes:

* ``palm``: the palm frame P, either ``{"frame": NAME}`` (a link or frame of the URDF; its +z is
  the approach direction and +x the closing axis unless ``approach`` / ``closing`` say otherwise,
  in that frame) or ``{"link": NAME, "origin": [x, y, z], "approach": [..], "closing": [..]}``
  (metres and unit vectors in that link's frame). approach: GraspIt's approach direction, out of
  the palm toward the object. closing: across the palm, from the finger side toward the opposed
  finger (the thumb, or the gripper's lone finger).
* ``palm_half_extents``: m, half width (across approach and closing) and half height (along
  closing) of the area in front of the palm that the starts keep clear of the object.
* ``opening``: m, the widest object extent along the grip axis that fits between the open
  fingers (ranks the approach candidates of ``--start auto``). The grip axis is the closing
  axis when the open fingertips spread along it, else the lateral one, approach x closing (a
  parallel gripper whose closing axis lies across its fingers; grasp.hand_palm.grip_axis).
  Default: the open fingertips' spread along the grip axis, centre to centre.
* ``root_link``: for a hand inside a whole-robot URDF, the hand's root link; every link not
  below it is cut away (models.hand_subtree).
* ``collision_link_names`` (cuRobo's word): the links that may carry force; ``clear_link_names``:
  links that must stay clear of the object (never carry force); ``self_collision_ignore``
  (cuRobo's word): {link: [links]} pairs whose self-collision is ignored.
* ``pre_grasp_posture`` (MoveIt's word): the joint values of the ``close`` start, the hand
  opened for the grasp; ``open_posture``: the hand wide open (the ``far`` start).
* ``standoff``, ``far_extra_standoff``: m, gaps of the starts (grasp.starts.StartSettings).

``load_hand_description`` reads and checks a file; every error is an InputError naming the file
and the field, what was wrong and what is accepted. Names of links, frames and joints are checked
against the robot later, when its plant is built (grasp.hand_palm).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sipcc_drake.errors import InputError
from sipcc_drake.json_file import json_type, read_json_file

#: The value of the optional ``schema`` field this module reads.
SCHEMA = "sipcc-hand/1"
#: Every top-level field accepted (others are refused, naming these).
FIELDS = ("schema", "comment", "name", "palm", "palm_half_extents", "opening", "root_link",
          "collision_link_names", "clear_link_names", "self_collision_ignore", "pre_grasp_posture",
          "open_posture", "standoff", "far_extra_standoff")
PALM_FIELDS = ("frame", "link", "origin", "approach", "closing")
#: Default half extents of the palm's clear area, m (when the description gives none).
DEFAULT_PALM_HALF_EXTENTS = (0.03, 0.03)
#: Largest angle between approach and closing off 90 degrees before they are refused, degrees
#: (the closing axis is then made exactly perpendicular to the approach).
PERPENDICULAR_TOLERANCE_DEG = 5.0


@dataclass(frozen=True)
class PalmFrame:
    """The palm frame P in a link or frame of the robot.

    frame: name of a link or frame of the robot's description. origin: (3,) m, P's origin in
    that frame (the centre of the palm face). approach: (3,) unit, GraspIt's approach direction
    in that frame. closing: (3,) unit, perpendicular to approach, toward the opposed finger.
    """

    frame: str
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    approach: tuple[float, float, float] = (0.0, 0.0, 1.0)
    closing: tuple[float, float, float] = (1.0, 0.0, 0.0)

    def to_json(self) -> dict:
        """The ``palm`` field of a hand description file."""
        return {"link": self.frame, "origin": list(self.origin), "approach": list(self.approach),
                "closing": list(self.closing)}


@dataclass(frozen=True)
class HandDescription:
    """A hand as docs/hand.md describes it (see the module docstring for each field).

    None in an optional field means: take the default (every collision link carries force,
    the palm's clear area DEFAULT_PALM_HALF_EXTENTS, the opening inferred from the open posture).
    source: the file it was read from (None: built in code or inferred).
    """

    palm: PalmFrame
    name: str | None = None
    palm_half_extents: tuple[float, float] | None = None
    opening: float | None = None
    root_link: str | None = None
    collision_link_names: tuple[str, ...] | None = None
    clear_link_names: tuple[str, ...] = ()
    self_collision_ignore: dict[str, tuple[str, ...]] = field(default_factory=dict)
    pre_grasp_posture: dict[str, float] = field(default_factory=dict)
    open_posture: dict[str, float] = field(default_factory=dict)
    standoff: float | None = None
    far_extra_standoff: float | None = None
    source: Path | None = None

    def ignored_pairs(self) -> set[frozenset[str]]:
        """The self_collision_ignore pairs as unordered pairs of link names."""
        return {frozenset((a, b)) for a, others in self.self_collision_ignore.items()
                for b in others if a != b}

    def to_json(self) -> dict:
        """The description as the JSON of a hand description file (fields left at None omitted)."""
        out: dict = {"schema": SCHEMA}
        if self.name is not None:
            out["name"] = self.name
        out["palm"] = self.palm.to_json()
        for key in ("palm_half_extents", "opening", "root_link", "collision_link_names"):
            value = getattr(self, key)
            if value is not None:
                out[key] = list(value) if isinstance(value, tuple) else value
        if self.clear_link_names:
            out["clear_link_names"] = list(self.clear_link_names)
        if self.self_collision_ignore:
            out["self_collision_ignore"] = {k: list(v) for k, v in self.self_collision_ignore.items()}
        out["pre_grasp_posture"] = dict(self.pre_grasp_posture)
        out["open_posture"] = dict(self.open_posture)
        for key in ("standoff", "far_extra_standoff"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        return out


class _Checker:
    """Field checks that word every error as ``hand description FILE: field F ...``."""

    def __init__(self, where: str) -> None:
        self.where = where

    def fail(self, name: str, problem: str) -> InputError:
        return InputError(f"{self.where}: field {name!r} {problem}")

    def text(self, value, name: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.fail(name, f"must be a non-empty string (a name in the robot's description), "
                                  f"got {json_type(value)}")
        return value.strip()

    def number(self, value, name: str, *, positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.fail(name, f"must be a finite number, got {json_type(value)} {str(value)[:40]}")
        if positive and not value > 0:
            raise self.fail(name, f"must be > 0 (metres), got {value!r}")
        return float(value)

    def vector(self, value, name: str, n: int, *, unit: bool = False) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != n:
            kind = "a unit direction" if unit else "metres"
            raise self.fail(name, f"must be a list of {n} numbers ({kind}), got {json_type(value)} "
                                  f"{str(value)[:60]}")
        v = np.array([self.number(x, f"{name}[{i}]") for i, x in enumerate(value)])
        if unit:
            norm = float(np.linalg.norm(v))
            if norm < 1e-9:
                raise self.fail(name, "must be a direction (a non-zero vector), got [0, 0, 0]")
            v = v / norm
        return tuple(float(x) for x in v)

    def names(self, value, name: str) -> tuple[str, ...]:
        if not isinstance(value, list):
            raise self.fail(name, f"must be a list of link names, got {json_type(value)}")
        out = tuple(self.text(v, f"{name}[{i}]") for i, v in enumerate(value))
        duplicates = sorted({n for n in out if out.count(n) > 1})
        if duplicates:
            raise self.fail(name, f"names {duplicates} more than once")
        return out

    def posture(self, value, name: str) -> dict[str, float]:
        if not isinstance(value, dict):
            raise self.fail(name, "must be an object {joint name: value (rad or m)}, "
                                  f"got {json_type(value)}")
        return {self.text(k, name): self.number(v, f"{name}.{k}") for k, v in value.items()}


def _palm(value, check: _Checker) -> PalmFrame:
    if not isinstance(value, dict):
        raise check.fail("palm", 'must be an object: {"frame": NAME} or {"link": NAME, "origin": [x, y, z], '
                                 f'"approach": [x, y, z], "closing": [x, y, z]}}, got {json_type(value)}')
    unknown = sorted(set(value) - set(PALM_FIELDS))
    if unknown:
        raise check.fail("palm", f"has unknown fields {unknown}; accepted: {list(PALM_FIELDS)}")
    if ("frame" in value) == ("link" in value):
        raise check.fail("palm", 'must name exactly one of "frame" (a link or frame whose +z approaches and '
                                 '+x closes) or "link" (with origin, approach and closing in it)')
    if "frame" in value:
        frame = check.text(value["frame"], "palm.frame")
        if "origin" in value:
            raise check.fail("palm.origin", 'is given with "frame"; the origin of "frame" is the palm centre '
                                            '(use "link" with "origin" for an offset)')
    else:
        frame = check.text(value["link"], "palm.link")
        for key in ("origin", "approach", "closing"):
            if key not in value:
                raise check.fail(f"palm.{key}", 'is missing: with "link", give origin (m), approach and '
                                                'closing (directions) in that link\'s frame')
    origin = check.vector(value.get("origin", [0.0, 0.0, 0.0]), "palm.origin", 3)
    approach = np.array(check.vector(value.get("approach", [0.0, 0.0, 1.0]), "palm.approach", 3, unit=True))
    closing = np.array(check.vector(value.get("closing", [1.0, 0.0, 0.0]), "palm.closing", 3, unit=True))
    off = math.degrees(math.asin(min(1.0, abs(float(approach @ closing)))))
    if off > PERPENDICULAR_TOLERANCE_DEG:
        raise check.fail("palm.closing", f"must be perpendicular to palm.approach (within "
                                         f"{PERPENDICULAR_TOLERANCE_DEG:g} deg); they are "
                                         f"{90 - off:.1f} deg apart")
    closing = closing - (closing @ approach) * approach
    closing = closing / np.linalg.norm(closing)
    return PalmFrame(frame=frame, origin=origin, approach=tuple(float(x) for x in approach),
                     closing=tuple(float(x) for x in closing))


def hand_description_from_dict(data, where: str, source: Path | None = None) -> HandDescription:
    """A HandDescription from parsed JSON; InputError naming ``where`` and the field otherwise."""
    check = _Checker(where)
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected a JSON object with at least a \"palm\" field, "
                         f"got {json_type(data)}")
    unknown = sorted(set(data) - set(FIELDS))
    if unknown:
        raise InputError(f"{where}: unknown fields {unknown}; accepted: {list(FIELDS)} (docs/hand.md)")
    if "schema" in data and data["schema"] != SCHEMA:
        raise check.fail("schema", f"must be {SCHEMA!r} (or left out), got {data['schema']!r}")
    if "palm" not in data:
        raise check.fail("palm", 'is missing: say where the palm is, e.g. {"frame": "panda_hand_tcp"}')
    palm = _palm(data["palm"], check)
    kwargs: dict = {"palm": palm, "source": source}
    if "name" in data:
        kwargs["name"] = check.text(data["name"], "name")
    if "palm_half_extents" in data:
        extents = check.vector(data["palm_half_extents"], "palm_half_extents", 2)
        if min(extents) <= 0:
            raise check.fail("palm_half_extents", f"must be 2 numbers > 0 (m), got {list(extents)}")
        kwargs["palm_half_extents"] = extents
    for key in ("opening", "standoff", "far_extra_standoff"):
        if key in data:
            kwargs[key] = check.number(data[key], key, positive=True)
    if "root_link" in data:
        kwargs["root_link"] = check.text(data["root_link"], "root_link")
    if "collision_link_names" in data:
        links = check.names(data["collision_link_names"], "collision_link_names")
        if not links:
            raise check.fail("collision_link_names", "is empty: name at least one link that may carry force "
                                                     "(or leave the field out: every collision link)")
        kwargs["collision_link_names"] = links
    if "clear_link_names" in data:
        kwargs["clear_link_names"] = check.names(data["clear_link_names"], "clear_link_names")
        both = sorted(set(kwargs["clear_link_names"]) & set(kwargs.get("collision_link_names", ())))
        if both:
            raise check.fail("clear_link_names", f"names {both}, which collision_link_names also names: "
                                                 "a link either may carry force or must stay clear")
    if "self_collision_ignore" in data:
        value = data["self_collision_ignore"]
        if not isinstance(value, dict):
            raise check.fail("self_collision_ignore", "must be an object {link: [links it may touch]} "
                                                      f"(cuRobo's form), got {json_type(value)}")
        kwargs["self_collision_ignore"] = {
            check.text(k, "self_collision_ignore"): check.names(v, f"self_collision_ignore.{k}")
            for k, v in value.items()}
    for key in ("pre_grasp_posture", "open_posture"):
        if key in data:
            kwargs[key] = check.posture(data[key], key)
    return HandDescription(**kwargs)


def load_hand_description(path: str | os.PathLike) -> HandDescription:
    """The hand description in the JSON file ``path``; InputError naming the file and field."""
    path = Path(path)
    data = read_json_file(path, "hand description")
    return hand_description_from_dict(data, f"hand description {str(path)!r}", source=path.resolve())

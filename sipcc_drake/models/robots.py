"""Robot models: a description file (URDF or SDFormat), its mimic couplings, how it is mounted.

The floating base's frame on the base body comes from the optional sidecar
<description stem>.grasp.json ("floating_base_rpy", rad).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from sipcc_drake.errors import ModelError
from sipcc_drake.json_file import json_type, read_json_file
from sipcc_drake.models.description_intake import prepare_description
from sipcc_drake.models.packages import package_paths_of
from sipcc_drake.models.registry import (
    ROBOT_SUFFIXES,
    ROBOTS,
    local_tag,
    locate_model,
    parse_xml,
    require_file,
)


class Coupling(NamedTuple):
    """A joint coupling q[joint] = multiplier * q[mimicked_joint] + offset (rad or m)."""

    joint: str
    mimicked_joint: str
    multiplier: float
    offset: float


@dataclass(frozen=True)
class RobotModel:
    """A robot description file and how it is mounted.

    name: registry name or the file's stem. description_path: URDF or SDFormat file.
    floating_base: the scene adds an RpyFloatingJoint between world and the base body.
    couplings: the description's mimic couplings, for the solver's linear equality constraints.
    """

    name: str
    description_path: Path
    floating_base: bool = True
    couplings: tuple[Coupling, ...] = ()
    #: (roll, pitch, yaw) rad of the frame F on the base body that the floating joint moves
    #: (R_BF); chosen so that the robot's usual working orientation is near rpy = 0, far from
    #: the RPY singularity at pitch = +/-90 deg. Read from "floating_base_rpy" of the optional
    #: sidecar <description stem>.grasp.json.
    base_frame_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: The file handed to Drake's parser: description_path itself, or its rewritten copy in the
    #: cache (models.description_intake: package URIs resolved, meshes converted to OBJ, unusable
    #: mimic tags dropped). None: description_path.
    parse_path: Path | None = None
    #: (NAME, folder) pairs package:// URIs were resolved with first (``--package-path``).
    package_paths: tuple[tuple[str, Path], ...] = ()
    #: What the intake changed or left out, one line each (empty: the file is parsed as it is).
    intake_notes: tuple[str, ...] = ()

    @property
    def drake_path(self) -> Path:
        """The file to hand Drake's parser (parse_path, else description_path)."""
        return self.parse_path if self.parse_path is not None else self.description_path


def _couplings_of(path: Path) -> tuple[Coupling, ...]:
    """Mimic couplings of a URDF (<mimic>) or SDFormat (<drake:mimic>) description."""
    out = []
    for joint in parse_xml(path).iter():
        if local_tag(joint.tag) != "joint":
            continue
        for child in joint:
            if local_tag(child.tag) != "mimic":
                continue
            try:
                out.append(Coupling(joint.get("name", ""), child.attrib["joint"],
                                    float(child.get("multiplier", 1.0)), float(child.get("offset", 0.0))))
            except (KeyError, ValueError) as e:
                raise ModelError(f"description {str(path)!r}: joint {joint.get('name')!r} has a bad "
                                 f"mimic element {child.attrib}: "
                                 "needs joint=, numeric multiplier=/offset=") from e
    return tuple(out)


def resolve_robot(name_or_path: str | os.PathLike, *, floating_base: bool = True,
                  package_paths=None, cache_dir: str | Path | None = None) -> RobotModel:
    """A built-in robot by name (see ROBOTS) or a .urdf/.sdf file by path.

    package_paths: where packages named by package:// URIs live, searched first: ``NAME=DIR``
    strings, (NAME, DIR) pairs or a {NAME: DIR} mapping (models.packages lists what else is
    searched). cache_dir: where a rewritten copy of the description and converted meshes go
    (models.description_intake; default cache.default_cache_dir()). The user's files are
    never modified. Raises ModelError for an unknown name, an unsupported suffix or a missing
    file, UnresolvedPackageError (an InputError) for a package found nowhere.
    """
    path, name = locate_model("robot", "robot description", str(name_or_path), ROBOTS, ROBOT_SUFFIXES)
    require_file(path, "robot description")
    packages = package_paths_of(package_paths)
    prepared = prepare_description(path, package_paths=packages, cache_dir=cache_dir)
    return RobotModel(name=name, description_path=path.resolve(), floating_base=floating_base,
                      couplings=_couplings_of(prepared.parse_path), base_frame_rpy=_base_frame_rpy(path),
                      parse_path=prepared.parse_path if prepared.rewritten else None,
                      package_paths=packages, intake_notes=prepared.changes + prepared.dropped)


def _base_frame_rpy(path: Path) -> tuple[float, float, float]:
    sidecar = path.with_name(path.stem + ".grasp.json")
    if not sidecar.is_file():
        return (0.0, 0.0, 0.0)
    data = read_json_file(sidecar, "grasp sidecar", ModelError)
    if not isinstance(data, dict):
        raise ModelError(f"grasp sidecar {str(sidecar)!r}: expected a JSON object, got {json_type(data)}")
    try:
        values = data.get("floating_base_rpy", [0.0, 0.0, 0.0])
        rpy = tuple(float(v) for v in values)
    except (ValueError, TypeError, AttributeError) as e:
        raise ModelError(f"{sidecar}: floating_base_rpy must be 3 numbers (rad): {e}") from e
    if len(rpy) != 3 or not all(math.isfinite(v) for v in rpy):
        raise ModelError(f"{sidecar}: floating_base_rpy must be 3 finite numbers (rad), got {values!r}")
    return rpy

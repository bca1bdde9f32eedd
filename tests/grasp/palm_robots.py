"""One-link test robots (a palm whose collision geometries are boxes) and their hand descriptions,
shared by the grasp tests that press simple shapes against an object."""

from __future__ import annotations

import json
from pathlib import Path

_INERTIAL = ('<inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" '
             'iyz="0"/></inertial>')


def box_collision(name: str, size: tuple[float, float, float], y: float = 0.0) -> str:
    """A URDF <collision> box of size (m), offset y (m) along the palm's y axis."""
    return (f'<collision name="{name}"><origin xyz="0 {y} 0"/><geometry><box size="{size[0]} {size[1]} '
            f'{size[2]}"/></geometry></collision>')


def palm_robot(tmp_path: Path, name: str, collisions: str) -> tuple[str, str]:
    """(URDF path, hand description path) of a robot of one body "palm" with the given collision
    XML, approaching along +x and closing along +y."""
    urdf = Path(tmp_path) / f"{name}.urdf"
    urdf.write_text(f'<robot name="{name}"><link name="palm">{_INERTIAL}{collisions}</link></robot>')
    hand = Path(tmp_path) / f"{name}.json"
    hand.write_text(json.dumps({"palm": {"link": "palm", "origin": [0, 0, 0], "approach": [1, 0, 0],
                                         "closing": [0, 1, 0]}}))
    return str(urdf), str(hand)

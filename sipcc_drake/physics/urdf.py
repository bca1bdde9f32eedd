"""Reading a result's robot URDF as XML, for the engines that rewrite it before loading it."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from sipcc_drake.errors import ModelError


def read_urdf(urdf: str | Path) -> ET.ElementTree:
    """The parsed URDF; ModelError (naming the result's field robot.urdf) unless it is readable
    XML whose root element is <robot>."""
    try:
        tree = ET.parse(urdf)
    except (OSError, ET.ParseError) as e:
        raise ModelError(f"robot.urdf: cannot read {urdf}: {e}") from e
    root = tree.getroot()
    if root.tag != "robot":
        raise ModelError(f"robot.urdf: {urdf} is not a URDF (root element <{root.tag}>, expected <robot>)")
    return tree

"""Where the pip package example-robot-data (a test dependency) keeps its robots, and its five hands.

The project references these files where the package installed them; it never copies them.
"""

from __future__ import annotations

import importlib.metadata
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest


def example_robot_data_share() -> Path | None:
    """<site-packages>/cmeel.prefix/share/example-robot-data, or None when the package is absent."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    share = Path(dist.locate_file("cmeel.prefix/share/example-robot-data"))
    return share if (share / "robots").is_dir() else None


SHARE = example_robot_data_share()
requires_example_robot_data = pytest.mark.skipif(
    SHARE is None, reason="pip package example-robot-data not installed (it is in the test extra)")

#: hand -> (URDF relative to robots/, regular expression of the hand's link names)
HANDS = {
    "allegro": ("allegro_hand_description/urdf/allegro_right_hand.urdf", r".*"),
    "panda_hand": ("panda_description/urdf/panda.urdf", r"panda_(hand|leftfinger|rightfinger)$"),
    "g1_dex3": ("g1_description/urdf/g1_29dof_with_hand_rev_1_0.urdf", r"right_hand_.*"),
    "psyonic": ("alex_description/urdf/alex_psyonic_hands.urdf", r"(RightPsyonicAbilityBaseLink|Right_.*)"),
    "talos_gripper": ("talos_data/robots/talos_full_v2.urdf", r"gripper_left_.*"),
}


def hand_urdf(hand: str) -> Path:
    """The package's own URDF of a hand (or of the whole robot holding it)."""
    assert SHARE is not None
    return SHARE / "robots" / HANDS[hand][0]


def hand_links(hand: str) -> list[str]:
    """The hand's links that have collision geometry, read off the package's URDF."""
    pattern = re.compile(HANDS[hand][1])
    root = ET.parse(hand_urdf(hand)).getroot()
    return [link.get("name") for link in root.iter("link")
            if pattern.fullmatch(link.get("name", "")) and link.find("collision") is not None]

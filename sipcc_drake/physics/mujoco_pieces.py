"""Which convex pieces the MuJoCo object is given (MujocoSettings.object_pieces), for mujoco_model.py.

MuJoCo collides convex shapes only: a convex object is its own mesh; a non-convex one becomes
CoACD pieces (coacd_pieces.py) or one thin prism under each triangle (mujoco_surface_prisms.py),
and "auto" takes prisms for a thin-walled object and CoACD otherwise. Apart from mujoco_model.py
(was part of it) because the choice is a concept of its own: mujoco_model.py turns the chosen
pieces into geoms.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from sipcc_drake.errors import InputError
from sipcc_drake.physics.coacd_pieces import ConvexPieces, convex_pieces
from sipcc_drake.physics.mujoco_settings import MujocoSettings
from sipcc_drake.physics.mujoco_surface_prisms import surface_prisms
from sipcc_drake.physics.scene import HoldScene


def object_pieces(scene: HoldScene, mujoco_settings: MujocoSettings, *,
                  cache_dir: str | Path | None = None) -> ConvexPieces:
    """The object's convex pieces as mujoco_settings.object_pieces asks ("coacd", "prisms", "auto")."""
    mujoco_settings = resolved_pieces(scene, mujoco_settings)
    if mujoco_settings.object_pieces == "coacd":
        return convex_pieces(scene.object.mesh_path, mujoco_settings.coacd, cache_dir=cache_dir,
                             allow_decompose=mujoco_settings.allow_decompose)
    if mujoco_settings.object_pieces == "prisms":
        return surface_prisms(scene.object.mesh_path, mujoco_settings.prisms, cache_dir=cache_dir)
    raise InputError(
        f"mujoco object_pieces {mujoco_settings.object_pieces!r}: accepted 'coacd', 'prisms', 'auto'")


def resolved_pieces(scene: HoldScene, mujoco_settings: MujocoSettings) -> MujocoSettings:
    """mujoco_settings with object_pieces "auto" made "prisms" (thin-walled object) or "coacd"."""
    if mujoco_settings.object_pieces != "auto":
        return mujoco_settings
    kind = "prisms" if thin_walled(scene.object.mesh_path) else "coacd"
    return dataclasses.replace(mujoco_settings, object_pieces=kind)


#: an object whose 2 * volume / area is below this (m) is thin-walled: "auto" gives it prisms
THIN_WALL_M = 0.01


def thin_walled(mesh_path) -> bool:
    """2 * volume / area of the closed mesh below THIN_WALL_M (the bowl 3 mm, the sphere 42 mm)."""
    from sipcc_drake.geometry.mesh_io import load_mesh_arrays, mesh_volume_and_area

    volume, area = mesh_volume_and_area(*load_mesh_arrays(mesh_path))
    return 2.0 * volume / area < THIN_WALL_M


def pieces_note(name: str, pieces: ConvexPieces, ms: MujocoSettings) -> str:
    """The model note saying what the object's collision shape is (convex, prisms or CoACD pieces)."""
    if pieces.convex:
        return f"object {name}: convex, its own mesh is its collision shape"
    if ms.object_pieces == "prisms":
        return (f"object {name}: {len(pieces.pieces)} surface prisms (the exact surface; depth "
                f"{pieces.fit.get('min_depth_m', 0) * 1e3:.2f}-{ms.prisms.max_depth_m * 1e3:g} mm, "
                f"median {pieces.fit.get('median_depth_m', 0) * 1e3:.2f} mm; {pieces.source})")
    fit = pieces.fit
    proud = (f"; they stand up to {fit['outside_max_m'] * 1e3:.2f} mm proud of the surface "
             f"(99 %: {fit['outside_p99_m'] * 1e3:.2f} mm)") if "outside_max_m" in fit else ""
    took = f", CoACD {pieces.seconds:.0f} s" if pieces.seconds else ""
    return (f"object {name}: {len(pieces.pieces)} CoACD pieces (threshold {ms.coacd.threshold}, from "
            f"{pieces.source}{took}){proud}")

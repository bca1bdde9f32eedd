"""Regenerate the committed convex pieces of the built-in non-convex objects (bowl, wine glass).

Run: `.venv/bin/python models/make_coacd.py [bowl wineglass ...]` (needs pip `coacd`).

The MuJoCo hold check (sipcc_drake/physics/mujoco_engine.py) collides convex shapes only, so a
non-convex object is given to it as CoACD pieces (sipcc_drake/physics/coacd_pieces.py). One
decomposition takes many minutes (benchmarks/baselines/README.md), so the pieces of
the built-in objects are committed as models/objects/<name>.coacd.npz (keyed on the mesh digest
and the CoACD parameters; a stale file is ignored, not used). This script runs CoACD once per
object (or takes the pieces from the geometry cache when they are there) and writes those files.
Convex objects (sphere, big_sphere) need none.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from sipcc_drake.geometry.mesh_io import load_mesh  # noqa: E402
from sipcc_drake.physics.coacd_pieces import (  # noqa: E402
    CoacdSettings,
    convex_pieces,
    piece_fit,
    sidecar_path,
    write_pieces,
)

DEFAULT_OBJECTS = ("bowl", "wineglass")


def main() -> None:
    """Write models/objects/<name>.coacd.npz for each object named (default: bowl, wineglass)."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("objects", nargs="*", default=list(DEFAULT_OBJECTS),
                        help="object names under models/objects")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    settings = CoacdSettings()
    for name in args.objects:
        mesh_path = HERE / "objects" / f"{name}.obj"
        start = time.perf_counter()
        pieces = convex_pieces(mesh_path, settings)
        if pieces.convex:
            print(f"{name}: convex, no pieces needed")
            continue
        fit = pieces.fit
        if not fit:
            mesh = load_mesh(mesh_path)
            fit = piece_fit(mesh.vertices, mesh.faces, pieces.pieces)
        out = sidecar_path(mesh_path)
        write_pieces(out, pieces.pieces, key=pieces.key, digest=pieces.digest, settings=settings,
                     seconds=pieces.seconds, fit=fit)
        out.chmod(0o644)  # a committed file (the cache writes 0600 temporaries)
        print(f"{name}: {len(pieces.pieces)} pieces ({pieces.source}, CoACD {pieces.seconds:.0f} s, "
              f"this run {time.perf_counter() - start:.0f} s) -> {out} ({out.stat().st_size / 1024:.0f} KB); "
              f"pieces stand up to {fit['outside_max_m'] * 1e3:.2f} mm off the surface "
              f"(99 %: {fit['outside_p99_m'] * 1e3:.2f} mm), leave it uncovered by up to "
              f"{fit['uncovered_max_m'] * 1e3:.3f} mm")


if __name__ == "__main__":
    main()

"""sipcc-view: draw a saved sipcc-grasp JSON result in Meshcat, or write it as standalone HTML.

Without --html: starts Meshcat on localhost, prints its URL and serves until Ctrl-C.
With --html OUT: writes a self-contained HTML page (works offline; the iterations, when the
result holds them, are an animation to scrub in the page's Animations controls) and exits;
add --serve to keep the live view as well.
The robot is rebuilt from the result's robot.urdf and the object from object.mesh / X_WO.
Exit status: 0 drawn, 2 unreadable result (missing file, invalid JSON, missing fields, model files gone)
or an --html path that cannot be written, 130 interrupted while loading.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from apps._common import check_writable
from sipcc_drake.errors import InputError, SipccError
from sipcc_drake.viz import (
    GraspViewer,
    ViewerSettings,
    load_result_json,
    scene_from_result_json,
    write_result_html,
)


def build_parser() -> argparse.ArgumentParser:
    """The command line; viewer defaults come from ViewerSettings."""
    defaults = ViewerSettings()
    parser = argparse.ArgumentParser(prog="sipcc-view", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("result", type=Path, help="a JSON result written by sipcc-grasp --json")
    parser.add_argument("--html", type=Path, help="write a standalone HTML page here")
    parser.add_argument("--serve", action="store_true",
                        help="with --html: also serve the live view until Ctrl-C")
    parser.add_argument("--port", type=int, default=None,
                        help="Meshcat port (default: the first free one from 7000)")
    parser.add_argument("--force-scale", type=float, default=defaults.force_scale,
                        help="arrow length per newton, m/N (default: the largest final force is drawn 40%% "
                             "of the object's size)")
    parser.add_argument("--package-path", action="append", default=[], metavar="NAME=DIR",
                        help="folder of a package the robot's package://NAME/... URIs name (repeatable), "
                             "searched before the result's own robot.package_paths")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="-v: info logging; -vv: debug")
    return parser


def _meshcat(port: int | None):
    from pydrake.geometry import Meshcat, MeshcatParams

    if port is None:
        return Meshcat()
    params = MeshcatParams()
    params.port = port
    return Meshcat(params)


def main(argv: list[str] | None = None) -> int:
    """Run sipcc-view; returns the exit status."""
    args = build_parser().parse_args(argv)
    level = logging.WARNING if args.verbose == 0 else logging.INFO if args.verbose == 1 else logging.DEBUG
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    if args.verbose == 0:  # Drake logs each Meshcat's address at INFO; this app prints the one that matters
        logging.getLogger("drake").setLevel(logging.WARNING)
    settings = ViewerSettings(force_scale=args.force_scale)
    try:
        if args.html is not None:
            check_writable(args.html, "--html")
        data = load_result_json(args.result)
        if args.package_path:
            from sipcc_drake.models.packages import package_paths_of

            given = [[name, str(folder)] for name, folder in package_paths_of(args.package_path)]
            data["robot"]["package_paths"] = given + list(data["robot"].get("package_paths") or [])
        if args.html is not None:
            try:
                path = write_result_html(data, args.html, settings=settings)
            except OSError as e:
                raise InputError(f"--html {args.html}: cannot write the page: {e.strerror or e}") from e
            print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
            if not args.serve:
                return 0
        viewer = GraspViewer(scene_from_result_json(data), meshcat=_meshcat(args.port), settings=settings)
        viewer.start_recording()
        viewer.draw_result_json(data)
        viewer.stop_and_publish_recording()
    except SipccError as e:
        print(f"sipcc-view: error: {e}", file=sys.stderr)
        return 2
    except RuntimeError as e:  # Meshcat could not open its port
        print(f"sipcc-view: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # while loading or drawing: no traceback
        print("sipcc-view: interrupted", file=sys.stderr)
        return 130
    print(f"Meshcat: {viewer.url}  (status {data.get('status', '?')}; Ctrl-C to quit)", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        return 0


if __name__ == "__main__":
    sys.exit(main())

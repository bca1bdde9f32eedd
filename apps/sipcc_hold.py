"""sipcc-hold: check that a sipcc-grasp result holds in an independent physics simulation.

The robot is welded at the result's base pose, its joints held at q by a stiff PD plus
feed-forward torques that press with the result's contact forces; the object is free under
gravity. A robust result (sipcc-grasp --robust) presses with its squeeze (hold_contacts), its
joints held by a softer PD (--squeeze-stiffness) so that the contacts, not the joints, take it.
Settle: 2 s, pass when the object's centre moves < 5 mm and it turns < 5 degrees.
--push: then, from the settled state each time, a push of --push-scale times the weight at the
centre of mass along +x, -x, +y, -y, +z, -z for 1 s each; pass < 2 cm and < 15 degrees.
By default a control run without feed-forward (settle only) follows, which tells a cradle
(holds without it) from a squeeze; --no-feed-forward judges the run without feed-forward and
skips the control run. Settings: sipcc_drake/physics/settings.py; JSON: docs/hold_schema.md.

Exit status: 0 held, 1 did not hold, 2 bad input.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
from pathlib import Path

from apps._common import drop_stdout, write_json
from sipcc_drake.errors import InputError, SipccError
from sipcc_drake.physics.hold import ENGINES, hold_check
from sipcc_drake.physics.settings import HoldSettings


def build_parser() -> argparse.ArgumentParser:
    """Make the command line's parser, its defaults from HoldSettings."""
    defaults = HoldSettings()
    parser = argparse.ArgumentParser(
        prog="sipcc-hold", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("result", type=Path, help="a sipcc-grasp result JSON (docs/result_schema.md)")
    parser.add_argument("--push", action="store_true", help="also push the settled object in six directions")
    parser.add_argument(
        "--push-scale",
        type=float,
        default=defaults.push_scale,
        help="push force as a fraction of the object's weight (default %(default)s)",
    )
    parser.add_argument(
        "--engine",
        default="drake",
        choices=[*ENGINES, "both"],
        help="physics engine (default %(default)s; both: every engine, and where they disagree)",
    )
    parser.add_argument(
        "--no-feed-forward",
        action="store_true",
        help="judge the PD hold alone (no feed-forward torques) and skip the control run",
    )
    parser.add_argument(
        "--no-control",
        action="store_true",
        help="skip the control run (saves its time; the report then says no cradle/squeeze)",
    )
    parser.add_argument(
        "--time-step",
        type=float,
        default=defaults.time_step_s,
        help="simulation time step, s (default %(default)s)",
    )
    parser.add_argument(
        "--squeeze-stiffness",
        type=float,
        default=defaults.squeeze_joint_stiffness,
        help="joint stiffness a robust result (one with hold_contacts) is held with, N*m/rad "
        "(default %(default)s; README \"Robust grasps\")",
    )
    parser.add_argument(
        "--position-hold",
        action="store_true",
        help="hold a robust result's joints as stiffly as a plain one's (joint_stiffness)",
    )
    parser.add_argument("--json", type=Path, help="write the hold report here (docs/hold_schema.md)")
    parser.add_argument(
        "--html", type=Path, help="write an HTML replay of the Drake run here (works offline)"
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="-v: progress; -vv: debug")
    return parser


#: The hold_check arguments a library InputError may name, and the flags that set them.
FLAGS = {"html_path": "--html"}


def error_text(e: SipccError) -> str:
    """The error's message, with the flag in place of the library's argument name."""
    if isinstance(e, InputError) and e.field in FLAGS:
        return e.named(FLAGS[e.field])
    return str(e)


def main(argv: list[str] | None = None) -> int:
    """Run the hold check of one result; return the exit status."""
    args = build_parser().parse_args(argv)
    level = logging.WARNING if args.verbose == 0 else logging.INFO if args.verbose == 1 else logging.DEBUG
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    if not args.push_scale >= 0.0:
        print(f"sipcc-hold: error: --push-scale must be >= 0, got {args.push_scale}", file=sys.stderr)
        return 2
    if not args.time_step > 0.0:
        print(f"sipcc-hold: error: --time-step must be > 0, got {args.time_step}", file=sys.stderr)
        return 2
    if not args.squeeze_stiffness > 0.0:
        print(f"sipcc-hold: error: --squeeze-stiffness must be > 0, got {args.squeeze_stiffness}",
              file=sys.stderr)
        return 2
    squeeze = None if args.position_hold else args.squeeze_stiffness
    defaults = HoldSettings()
    damping = defaults.squeeze_joint_damping * args.squeeze_stiffness / defaults.squeeze_joint_stiffness
    settings = dataclasses.replace(defaults, push_scale=args.push_scale, time_step_s=args.time_step,
                                   squeeze_joint_stiffness=squeeze, squeeze_joint_damping=damping)
    try:
        report = hold_check(
            args.result,
            settings,
            args.engine,
            feed_forward=not args.no_feed_forward,
            control=not (args.no_feed_forward or args.no_control),
            push=args.push,
            html_path=args.html,
        )
    except SipccError as e:
        print(f"sipcc-hold: error: {' '.join(error_text(e).split())}", file=sys.stderr)
        return 2
    if args.json:
        try:
            write_json(report.to_json(), args.json)
        except OSError as e:
            print(f"sipcc-hold: error: cannot write {args.json}: {e}", file=sys.stderr)
            return 2
    try:
        print("\n".join(report.summary_lines()))
        if args.json:
            print(f"report written to {args.json}")
        if args.html:
            print(f"HTML written to {args.html}")
        sys.stdout.flush()
    except BrokenPipeError:
        drop_stdout()
    return 0 if report.held else 1


if __name__ == "__main__":
    sys.exit(main())

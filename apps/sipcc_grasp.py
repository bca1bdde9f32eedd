"""sipcc-grasp: find a robot pose that holds an object in force and torque balance (SIPCC).

Converged means the paper's success test holds and the object held in a physics settle (the
hold check, Drake, on by default; --no-hold-check: the success test only). An attempt whose
object falls is retried; a run in which none holds ends 'rejected'.

Exit status: 0 converged (the success test and, unless --no-hold-check, the hold check), 1 not
converged (the best iterate is still written; also 'rejected', and when Ctrl-C or SIGTERM
stopped the solve: status interrupted), 2 bad input (named on one line, checked before the
solve where it can be), 130 / 143 Ctrl-C / SIGTERM before the solve (nothing written).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
from pathlib import Path

from apps._common import (
    StopSignals,
    check_writable,
    drop_stdout,
    nonnegative_int,
    print_summary,
    write_json,
)
from sipcc_drake.errors import InputError, SipccError
from sipcc_drake.grasp import DiscretizationSettings
from sipcc_drake.grasp.case import GraspCase, prepare_case
from sipcc_drake.grasp.oracles import DEFAULT_ORACLE, ORACLES
from sipcc_drake.grasp.restarts import RestartSettings, solve_grasp_with_restarts
from sipcc_drake.grasp.robust_starts import other_starts_of
from sipcc_drake.grasp.scenarios import DEFAULT_SCALE, parse_robust
from sipcc_drake.grasp.settings import default_grasp_solver_settings
from sipcc_drake.physics.verify import record_hold_check, require_engines
from sipcc_drake.sipcc.mpcc.solve import SOLVER_NAMES

logger = logging.getLogger("sipcc-grasp")

#: The GraspCase fields and solver_settings arguments a library InputError may name, and the
#: flags that set them: the error line names the flag the user typed.
FLAGS = {
    "mass": "--mass",
    "com": "--com",
    "friction": "--friction",
    "object_pose": "--object-pose",
    "start": "--start",
    "cloud_res": "--cloud-res",
    "sdf_res": "--sdf-res",
    "max_iters": "--max-iters",
    "time_limit": "--time-limit",
    "robust": "--robust",
    "hand": "--hand",
    "engine": "--hold-engine",
}


def error_text(e: SipccError) -> str:
    """The error's message, with the flag in place of the library's field name."""
    if isinstance(e, InputError) and e.field in FLAGS:
        return e.named(FLAGS[e.field])
    return str(e)


def build_parser() -> argparse.ArgumentParser:
    """The command line, its defaults read from the settings dataclasses."""
    disc = DiscretizationSettings()
    solver = default_grasp_solver_settings()
    parser = argparse.ArgumentParser(prog="sipcc-grasp", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default="gripper",
                        help="built-in name (gripper, humanoid) or a URDF/SDFormat path")
    parser.add_argument("--package-path", action="append", default=[], metavar="NAME=DIR",
                        help="folder of a package the robot's package://NAME/... URIs name (repeatable); "
                             "also searched: ROS_PACKAGE_PATH, package.xml files above the description, "
                             "and installed layouts (share/NAME)")
    parser.add_argument("--hand", default=None, metavar="FILE.json",
                        help="hand description (docs/hand.md): palm frame, force and clear links, postures, "
                             "root link; default: the robot's grasp sidecar, else one inferred from the "
                             "robot's tree and printed on stderr")
    parser.add_argument("--object", default="sphere", dest="object_name",
                        help="built-in name (sphere, wineglass, bowl, big_sphere), a model file (.sdf/.urdf) "
                             "or a bare mesh (.obj/.stl/.ply)")
    parser.add_argument("--mass", type=float, help="object mass, kg (required for a bare mesh)")
    parser.add_argument("--com", type=float, nargs=3, metavar=("X", "Y", "Z"),
                        help="object centre of mass in its frame, m")
    parser.add_argument("--friction", type=float,
                        help="Coulomb friction coefficient (default: the object's, 0.7)")
    parser.add_argument("--object-pose", type=float, nargs=6, metavar=("X", "Y", "Z", "ROLL", "PITCH", "YAW"),
                        help="pose of the object frame in world, m and rad "
                             "(default: the case's, else identity)")
    parser.add_argument("--start", default=GraspCase.start,
                        help="auto (default: candidates around the object, the restarts take the next) | "
                             "close | far | circle:ANGLE_DEG:GAP_M (Table II sweep) | "
                             "approach:AZIMUTH_DEG:ELEVATION_DEG:ROLL_DEG:GAP_M (any side) | "
                             "a named start of the robot | comma-separated q values | "
                             "a JSON file ({'q': {name: value}} or a list)")
    parser.add_argument("--oracle", default=DEFAULT_ORACLE, type=str.upper, choices=sorted(ORACLES))
    parser.add_argument("--solver", default=solver.mpcc.solver, choices=list(SOLVER_NAMES))
    parser.add_argument("--cloud-res", type=float, default=None,
                        help=f"object cloud spacing, m (default {disc.cloud_res}; "
                             "the robot's own default if it has one)")
    parser.add_argument("--sdf-res", type=float, default=None,
                        help=f"link SDF voxel size, m (default {disc.sdf_res}; "
                             "the robot's own default if it has one)")
    parser.add_argument("--max-iters", type=int, default=solver.termination.max_outer_iterations,
                        help="outer iterations at most")
    parser.add_argument("--time-limit", type=float, default=None, help="wall-clock limit of the solve, s")
    parser.add_argument("--seed", type=nonnegative_int, default=0,
                        help="seed of the point-cloud sampling and the restarts (an integer >= 0)")
    parser.add_argument("--restarts", type=int, default=RestartSettings().max_restarts,
                        help="fresh attempts from perturbed starts when a run stalls (default %(default)s; "
                             "0: one run); --max-iters and --time-limit hold for all attempts together")
    parser.add_argument("--restart-oracle", type=str.upper, default=RestartSettings().restart_oracle,
                        choices=[*sorted(ORACLES), "SAME"],
                        help="oracle of the attempts after a stall (default %(default)s; SAME: --oracle's)")
    parser.add_argument("--no-guards", action="store_true",
                        help="no guard points in the MPCC, as in the paper "
                             "(default: guards for thin-walled objects)")
    parser.add_argument("--robust", nargs="?", const=str(DEFAULT_SCALE), default=None, metavar="SCALE|FILE",
                        help="robust grasp: also hold, at the same contacts, pushes of SCALE * m * g at the "
                             "centre of mass along +-x, +-y, +-z, each with its own force field "
                             f"(no value: {DEFAULT_SCALE}); or a JSON file of wrenches "
                             "({'wrenches': [[fx, fy, fz(, tx, ty, tz)], ...]}, N and N*m, world)")
    parser.add_argument("--json", type=Path, help="write the JSON result here")
    parser.add_argument("--meshcat", action="store_true",
                        help="show the optimization live in Drake's Meshcat (prints its localhost URL)")
    parser.add_argument("--html", type=Path,
                        help="write a standalone HTML of the result (scrubbable iterations, final forces)")
    hold = parser.add_mutually_exclusive_group()
    hold.add_argument("--hold-check", dest="hold_check", action="store_true", default=True,
                      help="the default: converged must also hold in physics (sipcc-hold's settle test, "
                           "Drake): an attempt whose object falls is retried, and a run where none holds "
                           "ends 'rejected'; the last check's report is the JSON's 'hold'. A --robust "
                           "result is pressed with its squeeze (hold_contacts), as sipcc-hold does")
    hold.add_argument("--no-hold-check", dest="hold_check", action="store_false",
                      help="skip the hold check: converged then means the paper's success test only "
                           "(the JSON's 'hold' is null, settings.hold_check false)")
    parser.add_argument("--hold-engine", choices=("drake", "mujoco", "both"), default="drake",
                        help="engine of the hold check (default drake; mujoco and both need the "
                             "'physics' extra)")
    parser.add_argument("--hold-push", action="store_true",
                        help="the hold check also pushes the settled object six ways (sipcc-hold --push; "
                             "reported, the settle decides)")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="-v: a line per iteration; -vv: debug")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run sipcc-grasp; the exit status (module docstring)."""
    args = build_parser().parse_args(argv)
    with StopSignals() as stop:
        try:
            return _run(args, stop)
        except KeyboardInterrupt:  # before the solve (loading, building geometry), or a second one
            print(f"sipcc-grasp: interrupted ({stop.name}) before a result was ready; nothing written",
                  file=sys.stderr)
            return stop.exit_status


def _run(args: argparse.Namespace, stop: StopSignals) -> int:
    level = logging.WARNING if args.verbose == 0 else logging.INFO if args.verbose == 1 else logging.DEBUG
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        for flag, path in (("--json", args.json), ("--html", args.html)):
            if path is not None:  # before the solve: a typo must not cost its minutes
                check_writable(path, flag)
        case = GraspCase(
            robot=args.robot,
            object=args.object_name,
            mass=args.mass,
            com=tuple(args.com) if args.com else None,
            friction=args.friction,
            object_pose=tuple(args.object_pose) if args.object_pose else None,
            start=args.start,
            cloud_res=args.cloud_res,
            sdf_res=args.sdf_res,
            seed=args.seed,
            package_paths=tuple(args.package_path),
            hand=args.hand,
        )
        robust = parse_robust(args.robust) if args.robust is not None else None  # before the geometry
        if args.hold_check:
            require_engines(args.hold_engine)  # MuJoCo is an extra: refused before the geometry
        inputs = prepare_case(case)
        if robust is not None:  # its plain grasp's other starts (RobustSolveSettings.other_plain_starts)
            robust = dataclasses.replace(robust, other_starts=other_starts_of(inputs))
        if inputs.hand_inferred:
            print(f"sipcc-grasp: no --hand given and robot {inputs.setup.scene.robot.name!r} has no grasp "
                  "sidecar; inferred this hand description (docs/hand.md; copy it into a file, check it, "
                  "and pass it with --hand):", file=sys.stderr)
            print(json.dumps(inputs.hand.to_json(), indent=1), file=sys.stderr, flush=True)
        settings = inputs.solver_settings(
            solver=args.solver, max_iters=args.max_iters, time_limit=args.time_limit,
            guards=not args.no_guards,
        )
        callback, viewer = None, None
        if args.meshcat or args.html:
            from sipcc_drake.viz import FrameRecorder, GraspViewer

            if args.meshcat:
                viewer = GraspViewer(inputs.setup)
                print(f"Meshcat: {viewer.url}", flush=True)
                viewer.draw_start(inputs.q_start)
                callback = viewer.callback
            else:
                viewer = FrameRecorder(inputs.setup)
                callback = viewer
        if args.restarts < 0:
            raise InputError(f"--restarts must be >= 0, got {args.restarts}")
        restart = RestartSettings(
            max_restarts=args.restarts, seed=args.seed,
            restart_oracle=None if args.restart_oracle == "SAME" else args.restart_oracle,
        )
        verify = None
        if args.hold_check:
            from sipcc_drake.physics import hold_verifier

            verify = _signals_wait(stop, hold_verifier(engine=args.hold_engine, push=args.hold_push,
                                                       case=inputs.describe()))
            callback = _stop_on_signal(stop, callback)
        result = solve_grasp_with_restarts(  # with --restarts 0, the single solve_grasp run
            inputs.setup, inputs.q_start, restart=restart, oracle=args.oracle, settings=settings,
            callback=callback, verify=verify, robust=robust,
            next_start=inputs.next_start if inputs.candidates and viewer is None else None,
        )
    except SipccError as e:
        print(f"sipcc-grasp: error: {error_text(e)}", file=sys.stderr)
        return 2
    signal_in_solve = stop.received is not None  # the solve stopped early; its result is written as any
    with stop.deferred():  # a signal now waits for the files: they are what the run was for
        code = _write_results(args, result, inputs, viewer, result.verification)
    if code:
        return code
    if stop.received is not None and not signal_in_solve:
        return stop.exit_status  # the signal came while writing: the files are complete
    if args.meshcat:
        viewer.draw_result(result)
    return 0 if result.converged else 1


def _signals_wait(stop: StopSignals, verify):
    """verify, with a signal during the hold check (seconds) only noted: its verdict is kept."""
    def verify_to_the_end(result):
        with stop.deferred():
            return verify(result)

    return verify_to_the_end


def _stop_on_signal(stop: StopSignals, callback):
    """The solve's callback, which also ends the next attempt at its first iteration once a
    signal came during a hold check (the run then ends as a stopped one, its files written)."""
    def stop_or_call(record, state):
        if stop.received is not None:
            return True
        return callback(record, state) if callback is not None else None

    return stop_or_call


def _write_results(args: argparse.Namespace, result, inputs, viewer, hold: dict | None = None) -> int:
    """Write --json and --html, then print the summary; 2 when a file could not be written."""
    data = result.to_json()
    data["settings"]["case"] = inputs.describe()
    record_hold_check(data, args.hold_check, args.hold_engine, args.hold_push)
    # the files first, so that a reader of stdout that goes away (`| head`) loses no result
    errors, written = [], []
    if args.json:
        try:
            write_json(data, args.json)
            written.append(f"result written to {args.json}")
        except OSError as e:
            errors.append(f"sipcc-grasp: error: --json {args.json}: cannot write the result: {_why(e)}")
    if args.html:
        from sipcc_drake.viz import write_result_html

        try:
            write_result_html(result, args.html, frames=viewer.frames)
            written.append(f"HTML written to {args.html}")
        except OSError as e:
            errors.append(f"sipcc-grasp: error: --html {args.html}: cannot write the page: {_why(e)}")
    try:
        print_summary(data)
        if hold is not None:
            verdict = hold["error"] if "error" in hold else "held" if hold["held"] else "did not hold"
            print(f"hold check  {verdict}")
        elif not args.hold_check:
            print("hold check  off (--no-hold-check)")
        for line in written:
            print(line)
        sys.stdout.flush()
    except BrokenPipeError:  # stdout's reader went away: the files are written
        drop_stdout()
    for line in errors:
        print(line, file=sys.stderr)
    return 2 if errors else 0


def _why(error: OSError) -> str:
    """Give an OSError's reason without the path (the message names it already)."""
    return error.strerror or str(error)


if __name__ == "__main__":
    sys.exit(main())

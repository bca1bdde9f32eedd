"""Independent checker for sipcc-grasp JSON results: the command line, and the names tests import.

The checker itself is sipcc_drake/checking/grasp_checker.py (importable from the package, so that
sipcc-batch runs it on every result); it recomputes balance, friction cones, contact distances,
penetration and self-collision from the JSON alone with numpy, scipy and trimesh, and imports
nothing else from sipcc_drake. This file re-exports its names for the tests and apps that load
``grasp_checker`` from tests/.

Usage: ``python tests/grasp_checker.py RESULT.json`` prints the report and exits 0 when it
passed, 1 when it failed, 2 when the file could not be read.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

_REPO = str(Path(__file__).resolve().parents[1])
if _REPO not in sys.path:  # this checkout's package, also when run as a script from anywhere
    sys.path.insert(0, _REPO)

from sipcc_drake.checking.grasp_checker import (  # noqa: E402
    CONTACT_DISTANCE_LIMIT_M,
    GAP_PER_NEWTON_LIMIT_M,
    PAPER_BALANCE_LIMIT,
    PAPER_GAP_LIMIT_NM,
    PAPER_PENETRATION_LIMIT_M,
    RELATIVE_FORCE_LIMIT,
    RELATIVE_TORQUE_LIMIT,
    CheckReport,
    ContactCheck,
    check_grasp_result,
    sample_surface_lattice,
)

__all__ = [
    "CONTACT_DISTANCE_LIMIT_M",
    "GAP_PER_NEWTON_LIMIT_M",
    "PAPER_BALANCE_LIMIT",
    "PAPER_GAP_LIMIT_NM",
    "PAPER_PENETRATION_LIMIT_M",
    "RELATIVE_FORCE_LIMIT",
    "RELATIVE_TORQUE_LIMIT",
    "CheckReport",
    "ContactCheck",
    "check_grasp_result",
    "main",
    "sample_surface_lattice",
]


def main(argv: list[str] | None = None) -> int:
    """Print the report for each JSON path; exit 0 if all passed, 1 if any failed, 2 if unreadable."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("results", nargs="+", type=Path, help="sipcc-grasp JSON result files")
    parser.add_argument("--cloud-spacing", type=float, default=1e-3,
                        help="surface sampling spacing, m (default 1e-3)")
    parser.add_argument("--contact-tolerance", type=float, default=CONTACT_DISTANCE_LIMIT_M,
                        help="max |distance| of a loaded contact to its link, m (default 2e-4)")
    parser.add_argument("--no-self-collision", action="store_true", help="skip the link-link check")
    args = parser.parse_args(argv)
    code = 0
    for path in args.results:
        try:
            report = check_grasp_result(
                path,
                cloud_spacing=args.cloud_spacing,
                contact_tolerance=args.contact_tolerance,
                check_self_collision=not args.no_self_collision,
            )
        except (OSError, ValueError, KeyError, TypeError) as e:
            print(f"{path}: cannot check: {type(e).__name__}: {e}", file=sys.stderr)
            return 2
        print(report.summary())
        if not report.passed:
            code = 1
    return code


if __name__ == "__main__":
    sys.exit(main())

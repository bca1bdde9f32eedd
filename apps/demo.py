"""The demo: the 3-finger gripper holds the wine glass (paper Fig. 1a, close start).

Prints the one-screen summary and writes results/demo.json and results/demo.html
(open the HTML in a browser: the iterations can be scrubbed under Open Controls).
"""

from __future__ import annotations

import argparse
import sys

from apps import sipcc_grasp


def main(argv: list[str] | None = None) -> int:
    """Run sipcc-grasp on the demo case; its exit status."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="results/demo", help="path stem of the .json and .html written")
    args = parser.parse_args(argv)
    return sipcc_grasp.main([
        "--robot", "gripper", "--object", "wineglass", "--start", "close",
        "--json", f"{args.out}.json", "--html", f"{args.out}.html",
    ])


if __name__ == "__main__":
    sys.exit(main())

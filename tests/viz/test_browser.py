"""A real browser (headless Chromium) opens the standalone HTML and must show the robot and the object.

Screenshots are written to results/screenshots/ in the repository (git-ignored) for a person to
look at: browser_result.png (a 3-iteration gripper + sphere solve, final frame) and
browser_arrows.png (the same scene with a hand-made frame of loaded points, to check that force
arrows render). `make test` installs Debian's chromium where it is missing.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from pydrake.geometry import Meshcat
from viz_helpers import SCREENSHOTS, small_solve

from sipcc_drake.viz import GraspFrame, GraspViewer, ViewerSettings, write_result_html

WINDOW = (1024, 768)
# --run-all-compositor-stages-before-draw: without it, chromium 156 hung in 3 of 10 runs of a
# recorded page with --virtual-time-budget (0 of 16 with it).
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--run-all-compositor-stages-before-draw"]
#: Seconds one chromium run may take (a run takes 2 to 12 s here), and runs tried before failing.
CHROMIUM_TIMEOUT_S = 90
CHROMIUM_ATTEMPTS = 2


def find_chromium() -> str | None:
    for candidate in ("/usr/bin/chromium", "chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(candidate)
        if found:
            return found
    return None


@pytest.fixture(scope="module")
def chromium():
    path = find_chromium()
    if path is None:
        pytest.skip("chromium not found (/usr/bin/chromium or on PATH); `make test` installs Debian's "
                    "chromium with apt-get when run as root")
    return path


def screenshot(chromium: str, html: Path, png: Path, tmp_path: Path, budget_ms: int) -> np.ndarray:
    """Open ``html`` in headless Chromium, let its scripts run for budget_ms of virtual time, save png."""
    png.parent.mkdir(parents=True, exist_ok=True)
    stderr = ""
    for attempt in range(CHROMIUM_ATTEMPTS):
        png.unlink(missing_ok=True)
        profile = tmp_path / f"profile-{png.stem}-{attempt}"
        command = [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--screenshot={png}",
                   f"--window-size={WINDOW[0]},{WINDOW[1]}", f"--virtual-time-budget={budget_ms}",
                   html.as_uri()]
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                   start_new_session=True)
        try:
            _, stderr = process.communicate(timeout=CHROMIUM_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)  # the chromium we started, with its helper processes
            _, stderr = process.communicate()
            stderr = f"timed out after {CHROMIUM_TIMEOUT_S} s; " + stderr
            continue
        if png.is_file():
            break
    assert png.is_file(), f"chromium wrote no screenshot in {CHROMIUM_ATTEMPTS} runs: {stderr[-2000:]}"
    print(f"screenshot: {png}")  # noqa: T201 (the path a person looks at)
    return np.asarray(Image.open(png).convert("RGB")).astype(int)


def body(image: np.ndarray) -> np.ndarray:
    """The picture without the top 30 rows (Meshcat's 'Open Controls' bar)."""
    return image[30:]


def dark_fraction(image: np.ndarray) -> float:
    return float((body(image).max(axis=2) < 70).mean())


def bluish_fraction(image: np.ndarray) -> float:
    r, g, b = (body(image)[..., i] for i in range(3))
    return float(((b - r > 25) & (b - g > 10)).mean())


def count(image: np.ndarray, kind: str) -> int:
    r, g, b = (body(image)[..., i] for i in range(3))
    if kind == "green":
        mask = (g - r > 50) & (g - b > 50)
    else:  # warm: the orange and red arrows, also where seen through the object
        mask = (r - b > 60) & (r - g > 40)
    return int(mask.sum())


@pytest.fixture(scope="module")
def empty_page(chromium, tmp_path_factory):
    """Screenshot of an empty Meshcat page: what a page that drew nothing looks like."""
    tmp = tmp_path_factory.mktemp("empty")
    html = tmp / "empty.html"
    html.write_text(Meshcat().StaticHtml())
    return screenshot(chromium, html, tmp / "empty.png", tmp, 1500)


def test_result_page_shows_robot_and_object(chromium, empty_page, tmp_path):
    """A converged grasp's page shows the dark robot, the blue object, loaded points and force arrows."""
    _, result, frames = small_solve(max_iters=100)
    assert result.converged, result.sipcc.reason
    # a fast animation, so the screenshot is taken on the final frame
    html = write_result_html(result, SCREENSHOTS / "browser_result.html", frames=frames,
                             settings=ViewerSettings(seconds_per_frame=0.1))
    image = screenshot(chromium, html, SCREENSHOTS / "browser_result.png", tmp_path, 5000)
    png = SCREENSHOTS / "browser_result.png"
    assert image.shape[:2] == (WINDOW[1], WINDOW[0])
    assert image.std() > 10 and len(np.unique(image.reshape(-1, 3), axis=0)) > 500, f"blank page: {png}"
    changed = float((np.abs(image - empty_page).max(axis=2) > 30).mean())
    assert changed > 0.03, f"only {changed:.1%} of pixels differ from an empty Meshcat page: {png}"
    assert dark_fraction(image) > 0.02, f"no robot (dark pixels {dark_fraction(image):.2%}): {png}"
    assert dark_fraction(empty_page) < 0.005
    assert bluish_fraction(image) > 0.005, f"no object (bluish pixels {bluish_fraction(image):.2%}): {png}"
    assert count(image, "green") > 30, f"loaded index points not visible: {png}"
    assert count(image, "warm") > 30, f"force arrows not visible: {png}"


def test_arrows_render_in_the_browser(chromium, tmp_path):
    """Loaded index points (green) and their orange/red force arrows show up in the browser."""
    pc, result, _ = small_solve()
    viewer = GraspViewer(pc.setup, meshcat=Meshcat())
    q = result.q
    angles = np.linspace(-0.6, 0.6, 7)
    normals = np.column_stack([np.cos(angles), np.zeros(7), np.sin(angles)])
    corners = viewer.scene_points_W(q)  # object box first (8 corners), then the robot's
    toward_robot = np.sign((corners[8:].mean(axis=0) - corners[:8].mean(axis=0))[0]) or 1.0
    normals[:, 0] *= toward_robot  # points on the side of the sphere that faces the fingers
    points = 0.063 * normals
    frame = GraspFrame(q, points, np.ones(7, dtype=bool), -4.0 * normals, np.tile([0.0, 0.0, 1.4], (7, 1)),
                       label="HAND-MADE FRAME\nNOT A SOLVER RESULT")
    viewer.draw(frame)
    html = SCREENSHOTS / "browser_arrows.html"
    html.write_text(viewer.static_html())
    image = screenshot(chromium, html, SCREENSHOTS / "browser_arrows.png", tmp_path, 1500)
    png = SCREENSHOTS / "browser_arrows.png"
    assert count(image, "green") > 30, f"loaded points not visible: {png}"
    assert count(image, "warm") > 100, f"force arrows not visible: {png}"

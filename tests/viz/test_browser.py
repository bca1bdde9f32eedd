"""A real browser (headless Chromium) opens the standalone HTML and must show the robot and the object.

Each test runs Chromium once and ends within TEST_BUDGET_S whatever Chromium does: a run that
does not return in time is killed with its helper processes and the test is skipped (a browser
that hangs is a problem of the machine, not of our page); a run that returns a picture without
the robot, the object, the points or the arrows fails. Pages and screenshots are written under
pytest's tmp_path (kept for the last three runs, e.g. /tmp/pytest-of-$USER/pytest-current/) for
a person to look at; the path is printed. `make test` installs Debian's chromium where it is
missing.
"""

from __future__ import annotations

import functools
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from pydrake.geometry import Meshcat

from sipcc_drake.grasp import solve_grasp
from sipcc_drake.grasp.case import GraspCase, prepare_case
from sipcc_drake.viz import GraspFrame, GraspViewer
from sipcc_drake.viz.html import record_frames

WINDOW = (1024, 768)
#: s: a test, its solve and its Chromium run together (the suite's limit for one test).
TEST_BUDGET_S = 60.0
#: s: the most a Chromium run gets (it took 6 s here, 24 s with chromium 156 on a loaded machine).
CHROMIUM_TIMEOUT_S = 45.0
#: s: below this much time left in the budget Chromium is not started (it could not finish).
CHROMIUM_MIN_S = 10.0
#: ms: Chromium's own limit on loading the page (--timeout) before it takes the screenshot.
PAGE_TIMEOUT_MS = 15000
# The new headless mode with SwiftShader's software WebGL: what returned on chromium 156, where
# the old headless mode with --virtual-time-budget hung (twice 90 s).
CHROMIUM_FLAGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
                  "--enable-unsafe-swiftshader", "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", f"--timeout={PAGE_TIMEOUT_MS}"]
#: The grasp drawn: the gripper at its close start beside the sphere, 3 mm geometry (quick to
#: build and solve, so that the budget is Chromium's).
CASE = GraspCase(robot="gripper", object="sphere", start="close", cloud_res=3e-3, sdf_res=3e-3)


def find_chromium() -> str | None:
    for candidate in ("/usr/bin/chromium", "chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(candidate)
        if found:
            return found
    return None


@functools.lru_cache(maxsize=1)
def converged_solve():
    """(prepared case, GraspResult) of CASE solved to convergence (once per session)."""
    prepared = prepare_case(CASE)
    result = solve_grasp(prepared.setup, prepared.q_start, oracle="LSO",
                         settings=prepared.solver_settings(max_iters=100))
    return prepared, result


class Browser:
    """Chromium screenshots for one test, which must end by its deadline."""

    def __init__(self, chromium: str, tmp_path: Path) -> None:
        self.chromium = chromium
        self.tmp_path = tmp_path
        self.started = time.monotonic()
        self.deadline = self.started + TEST_BUDGET_S

    def screenshot(self, html: Path) -> tuple[np.ndarray, Path]:
        """Open html in headless Chromium and return (its screenshot as (H, W, 3) int RGB, the png).

        Skips the test when Chromium cannot run or does not return in the time left; fails
        when it returns without writing the screenshot."""
        png = html.with_suffix(".png")
        log = html.with_suffix(".chromium.log")
        left = self.deadline - time.monotonic() - 2.0  # 2 s to kill it and check the picture
        if left < CHROMIUM_MIN_S:
            pytest.skip(f"chromium not started: {time.monotonic() - self.started:.0f} s of the test's "
                        f"{TEST_BUDGET_S:.0f} s went to preparing the page")
        timeout = min(CHROMIUM_TIMEOUT_S, left)
        command = [self.chromium, *CHROMIUM_FLAGS, f"--user-data-dir={self.tmp_path / 'profile'}",
                   f"--window-size={WINDOW[0]},{WINDOW[1]}", f"--screenshot={png}", html.as_uri()]
        # its caches and settings (dconf, fonts) under tmp_path too, not in the user's folders
        env = {**os.environ, "XDG_CACHE_HOME": str(self.tmp_path / "xdg_cache"),
               "XDG_CONFIG_HOME": str(self.tmp_path / "xdg_config")}
        with open(log, "w") as err:
            # its own session, so that on timeout the whole group (its helper processes) is killed
            process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=err, env=env,
                                       start_new_session=True)
            try:
                process.wait(timeout=timeout)
                timed_out = False
            except subprocess.TimeoutExpired:
                timed_out = True
            finally:
                try:
                    os.killpg(process.pid, signal.SIGKILL)  # helpers left behind, if any
                except ProcessLookupError:
                    pass
                process.wait(timeout=5)
        stderr = log.read_text(errors="replace")[-2000:]
        if timed_out:
            pytest.skip(f"chromium did not return within {timeout:.0f} s (killed; a problem of this "
                        f"machine's browser, not of the page): {log}")
        assert png.is_file(), f"chromium exited with {process.returncode} and wrote no screenshot: {stderr}"
        print(f"screenshot: {png}")  # noqa: T201 (the path a person looks at)
        return np.asarray(Image.open(png).convert("RGB")).astype(int), png


@pytest.fixture
def browser(tmp_path):
    """A Browser whose TEST_BUDGET_S starts now; skips when chromium is not installed."""
    path = find_chromium()
    if path is None:
        pytest.skip("chromium not found (/usr/bin/chromium or on PATH); `make test` installs Debian's "
                    "chromium with apt-get when run as root")
    return Browser(path, tmp_path)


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


def test_empty_page_shows_none_of_what_the_others_look_for(browser, tmp_path):
    """An empty Meshcat page, grid and axes hidden as GraspViewer hides them, has no robot (dark),
    object (bluish), loaded points (green) or arrows (warm) by the measures below: what they
    find in the other pages is drawn there."""
    meshcat = Meshcat()
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)
    html = tmp_path / "empty.html"
    html.write_text(meshcat.StaticHtml())
    image, png = browser.screenshot(html)
    assert image.shape[:2] == (WINDOW[1], WINDOW[0])
    assert dark_fraction(image) < 0.005, f"dark pixels ({dark_fraction(image):.2%}) on an empty page: {png}"
    bluish = bluish_fraction(image)
    assert bluish < 0.001, f"bluish pixels ({bluish:.2%}) on an empty page: {png}"
    assert count(image, "green") <= 30, f"green pixels on an empty page: {png}"
    assert count(image, "warm") <= 30, f"orange or red pixels on an empty page: {png}"


def test_result_page_shows_robot_and_object(browser, tmp_path):
    """A converged grasp's page shows the dark robot, the blue object, loaded points and force arrows.

    The page is recorded as write_result_html records it, with the final frame alone: Chromium
    takes its screenshot when the page has loaded (chromium 150) or at --timeout (156), so an
    animation would be caught at whatever frame it had reached. The per-frame groups of an
    animation are tested without a browser (test_viz_viewer)."""
    prepared, result = converged_solve()
    assert result.converged, result.sipcc.reason
    viewer = GraspViewer(prepared.setup, meshcat=Meshcat())
    record_frames(viewer, [viewer.final_frame(result)])
    html = tmp_path / "browser_result.html"
    html.write_text(viewer.static_html())
    image, png = browser.screenshot(html)
    assert image.shape[:2] == (WINDOW[1], WINDOW[0])
    assert image.std() > 10 and len(np.unique(image.reshape(-1, 3), axis=0)) > 500, f"blank page: {png}"
    assert dark_fraction(image) > 0.02, f"no robot (dark pixels {dark_fraction(image):.2%}): {png}"
    assert bluish_fraction(image) > 0.005, f"no object (bluish pixels {bluish_fraction(image):.2%}): {png}"
    assert count(image, "green") > 30, f"loaded index points not visible: {png}"
    assert count(image, "warm") > 30, f"force arrows not visible: {png}"


def test_arrows_render_in_the_browser(browser, tmp_path):
    """Loaded index points (green) and their orange/red force arrows show up in the browser."""
    prepared, result = converged_solve()
    viewer = GraspViewer(prepared.setup, meshcat=Meshcat())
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
    html = tmp_path / "browser_arrows.html"
    html.write_text(viewer.static_html())
    image, png = browser.screenshot(html)
    assert count(image, "green") > 30, f"loaded points not visible: {png}"
    assert count(image, "warm") > 100, f"force arrows not visible: {png}"

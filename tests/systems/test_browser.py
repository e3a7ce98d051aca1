"""The recorded HTML and the live Meshcat page render the scene in headless Chromium.

Simulation: from screenshots, the canvas is not blank, the object is drawn (its blue), and the
robot is drawn (the dark wrist, hand and fingers). `prepush view`: the page's DOM, once loaded,
lists the plan's path segments in Meshcat's scene tree, and the object is drawn. Skipped, with
the reason, when Chromium is missing (.ci/run installs the Debian package `chromium`).
"""

import json
import shutil
import signal
import socket
import subprocess
import sys

import numpy as np
import pytest

from drake_prepush.cli import main
from tests.systems.sim_plans import handmade_plan

pytestmark = [pytest.mark.browser, pytest.mark.slow]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def run_chromium(command: list, profile, attempts: int = 3, timeout_s: float = 45.0) -> subprocess.CompletedProcess:
    """One headless Chromium run; a run that hangs (headless Chromium's virtual-time budget now and then
    never ends: a screenshot took the 120 s timeout on this machine once, and the same tests passed in
    seconds in the runs before and after) is retried with a fresh profile, up to `attempts` runs."""
    for attempt in range(attempts):
        run = [arg.replace("{profile}", f"{profile}-{attempt}") for arg in command]
        try:
            return subprocess.run(run, check=True, capture_output=True, timeout=timeout_s, text=True)
        except subprocess.TimeoutExpired:
            if attempt + 1 == attempts:
                raise


def screenshot(url: str, out, profile, budget_ms: int = 8000, dom: bool = False):
    """The page's screenshot (RGB array) after `budget_ms` of virtual time; with `dom`, (screenshot,
    the page's DOM then) from the same Chromium run."""
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    command = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               "--user-data-dir={profile}", "--window-size=800,600", "--hide-scrollbars",
               f"--virtual-time-budget={budget_ms}", f"--screenshot={out}", *(["--dump-dom"] if dom else []), url]
    done = run_chromium(command, profile)
    import matplotlib.image
    image = matplotlib.image.imread(str(out))[..., :3]
    return (image, done.stdout) if dom else image


def dump_dom(url: str, profile, budget_ms: int = 8000) -> str:
    """The page's DOM after `budget_ms` of virtual time (Meshcat has built its scene tree by then)."""
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    command = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               "--user-data-dir={profile}", f"--virtual-time-budget={budget_ms}", "--dump-dom", url]
    return run_chromium(command, profile).stdout


def assert_scene_drawn(image):
    body = image[30:]                      # below Meshcat's "Open Controls" bar
    assert body.std() > 0.03, "the canvas is blank"
    blue = (body[..., 2] > 0.6) & (body[..., 2] - body[..., 0] > 0.35)
    dark = body.max(axis=2) < 0.2
    assert blue.sum() > 100, f"the object is not drawn ({blue.sum()} blue pixels)"
    assert dark.sum() > 200, f"the robot is not drawn ({dark.sum()} dark pixels)"


def test_recorded_html_plays_without_a_server(tmp_path, short_sim_run):
    html = short_sim_run.html
    assert short_sim_run.code == 0
    text = html.read_text()
    assert "<html" in text.lower() and "embedded-json" in text   # the scene is embedded
    image = screenshot(html.as_uri(), tmp_path / "recorded.png", tmp_path / "profile")
    assert_scene_drawn(image)


def test_live_meshcat_page_shows_the_scene(tmp_path, square):
    from pydrake.geometry import StartMeshcat
    from drake_prepush.systems.execute import Executor
    from drake_prepush.systems.station import build_station, frame_camera

    meshcat = StartMeshcat()
    station = build_station(square, meshcat=meshcat)
    frame_camera(meshcat, station)
    executor = Executor(station)
    executor.initialise(np.zeros(3), 0)
    executor.advance_to(0.2)               # publishes the scene to the live server
    image = screenshot(meshcat.web_url(), tmp_path / "live.png", tmp_path / "profile", budget_ms=10000)
    assert_scene_drawn(image)


def assert_object_drawn(image):
    body = image[30:]
    blue = (body[..., 2] > 0.6) & (body[..., 2] - body[..., 0] > 0.25)
    assert body.std() > 0.03, "the canvas is blank"
    assert blue.sum() > 2000, f"the object is not drawn ({blue.sum()} blue pixels)"


PATH_NAMES = ("segment_00_floor", "segment_01_left_wall")


@pytest.fixture(scope="module")
def two_pusher_plan(tmp_path_factory, square):
    path = tmp_path_factory.mktemp("view") / "two.json"
    plan = handmade_plan(square, [0.0, 0.0, 0.0], [("floor", 0.003, 0.3, 0.0, 0.05), ("left_wall", 0.004, 0.3, 0.0, 0.0)])
    path.write_text(json.dumps(plan))
    return path


def test_recorded_plan_view_loads_and_holds_the_path(tmp_path, two_pusher_plan):
    html = tmp_path / "view.html"
    assert main(["view", str(two_pusher_plan), "--record", str(html)]) == 0
    image, dom = screenshot(html.as_uri(), tmp_path / "view.png", tmp_path / "profile", dom=True)
    for name in PATH_NAMES:
        assert name in dom, f"{name} is not in the loaded page's scene tree"
    assert "Animations" in dom
    assert_object_drawn(image)


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("localhost", 0))
        return probe.getsockname()[1]


def test_served_plan_view_holds_the_path_until_interrupted(tmp_path, two_pusher_plan):
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    port = free_port()
    server = subprocess.Popen([sys.executable, "-m", "drake_prepush.cli", "view", str(two_pusher_plan),
                               "--port", str(port)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        lines = []
        while not lines or "Ctrl-C" not in lines[-1]:
            line = server.stdout.readline()
            assert line, f"prepush view ended early: {server.stderr.read()}"
            lines.append(line)
        url = f"http://localhost:{port}"
        assert url in lines[-1]
        dom = dump_dom(url, tmp_path / "profile")
        for name in PATH_NAMES:
            assert name in dom, f"{name} is not in the served page's scene tree"
        assert server.poll() is None, "the server stopped after the page was loaded"
        server.send_signal(signal.SIGINT)
        out, err = server.communicate(timeout=30)
    finally:
        if server.poll() is None:
            server.kill()
    assert server.returncode == 0, err
    assert ("".join(lines) + out + err).count(url) == 1       # the URL is printed once

"""The viser viewer, in-process: scene nodes, GUI handles, the timeline, files and HTTP.

No browser: each test starts a real viser server on a free port, drives the viewer
through its GUI handles (assigning a value runs the same callbacks as the browser),
and checks the nodes it would send.
"""

from __future__ import annotations

import argparse
import json
import math
import socket
import time

import httpx
import numpy as np
import pytest
import viser
from viser import transforms as vtf

from server.testing import free_port
from vsearch_core.behaviour import episode_behaviour
from vsearch_core.engine import Action, SearchEngine
from vsearch_core.envs.specs import TEST_LEVEL_START, make_spec
from vsearch_core.evaluation import play_episodes
from vsearch_core.policies import make_policy
from vsearch_core.replay import Replay
from webui.viewer import scene3d
from webui.viewer.app import LoadedReplay, ReplayViewer
from webui.viewer.cli import register

LEVEL = TEST_LEVEL_START


def port_is_free(port: int) -> bool:
    """Whether a server could listen on the port now (TIME_WAIT leftovers do not count)."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


def played(env: str, agent: str = "exhaustive", level: int = LEVEL):
    """(replay, scene) of one episode played through the engine."""
    spec = make_spec(env)
    engine = SearchEngine(spec, 1, pool_capacity=1)
    return play_episodes(engine, make_policy(agent, spec, seed=0), [level], seed=0)[0], engine.scene(0)


@pytest.fixture(scope="module")
def gaussian():
    return played("gaussian")


@pytest.fixture(scope="module")
def camera():
    return played("camera")


@pytest.fixture
def server():
    srv = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield srv
    srv.stop()


@pytest.fixture
def open_viewer(server):
    """A factory of viewers on the test's server, closed at teardown."""
    opened: list[ReplayViewer] = []

    def open_(replay_scene, **kwargs) -> ReplayViewer:
        replay, scene = replay_scene
        viewer = ReplayViewer(server, replay, scene=scene, **kwargs)
        opened.append(viewer)
        return viewer

    yield open_
    for viewer in opened:
        viewer.close()


def walked(segments: np.ndarray) -> int:
    """How many path segments have length (the rest are folded into the start)."""
    return int((np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1) > 1e-6).sum())


# ---- gaussian: image plane, path, outline -----------------------------------------------
def test_gaussian_nodes_and_gui_exist(open_viewer, gaussian):
    viewer = open_viewer(gaussian)
    layer = viewer.layer
    assert isinstance(layer, scene3d.FlatLayer)
    names = {h.name for h in (layer.image, layer.path, layer.outline, layer.start, *layer.targets)}
    assert {"/level/image", "/level/path", "/level/current", "/level/start"} <= names
    assert layer.relief_mesh is None  # gaussian scenes are flat
    replay, scene = gaussian
    # the controls open on step 0 of the replay, paused, targets hidden, the start cell's view shown
    assert (viewer.gui_step.min, viewer.gui_step.value, viewer.gui_step.max) == (0, 0, replay.steps)
    assert viewer.gui_play.label == "Play" and not viewer.gui_reveal.value and viewer.gui_speed.value >= 1
    for t in (0, replay.steps):
        viewer.gui_step.value = t
        shown = viewer.gui_view.image
        scale = shown.shape[0] // 64
        assert np.array_equal(shown[::scale, ::scale], scene.views[tuple(replay.positions[t])]), t
    viewer.gui_step.value = 0
    assert "| success | yes |" in viewer.gui_metrics.content
    b = episode_behaviour(gaussian[0])
    assert f"| revisits | {b.revisits} of {b.moves - b.blocked} moves |" in viewer.gui_metrics.content
    assert f"| cells visited | {b.cells_visited} |" in viewer.gui_metrics.content
    assert not viewer.gui_memory.visible  # baselines have no memory
    assert {a for a, _ in viewer.gui_commands} == set(Action)


def test_slider_moves_path_outline_and_found_markers(open_viewer, gaussian):
    replay, _ = gaussian
    viewer = open_viewer(gaussian)
    layer = viewer.layer
    assert walked(layer.path.points) == 0
    t = replay.found_steps[0] + 2
    viewer.gui_step.value = t
    assert walked(layer.path.points) == sum(a != b for a, b in zip(replay.positions[:t], replay.positions[1 : t + 1]))
    centre = layer.outline.points[:, 0, :2].mean(axis=0)
    np.testing.assert_allclose(centre, layer.frame.cell_xy(np.array(replay.positions[t]))[0], atol=1e-5)
    assert layer.found[0].visible and not layer.found[-1].visible
    assert f"step {t} / {replay.steps}" in viewer.gui_status.content
    viewer.gui_step.value = 0
    assert walked(layer.path.points) == 0 and not layer.found[0].visible


def test_targets_hidden_until_the_end_or_revealed(open_viewer, gaussian):
    replay, scene = gaussian
    viewer = open_viewer(gaussian)
    layer = viewer.layer
    red = np.array([255, 0, 0], np.uint8)
    assert not np.all(layer.image.image == red, axis=-1).any()  # painted over
    assert not any(b.visible for b in layer.targets)
    viewer.set_step(replay.steps)
    assert all(b.visible for b in layer.targets)
    assert np.array_equal(layer.image.image, scene.image)
    viewer.set_step(0)
    viewer.gui_reveal.value = True
    assert all(b.visible for b in layer.targets)


# ---- terrain: relief mesh ---------------------------------------------------------------
def test_terrain_relief_mesh_lifts_the_path(open_viewer):
    viewer = open_viewer(played("terrain"))
    layer = viewer.layer
    assert layer.relief_mesh is not None and layer.relief_mesh.name == "/level/relief"
    assert viewer.gui_relief.visible and not layer.image.visible
    lifted = layer.points[:, 2].copy()
    assert lifted.max() > scene3d.PATH_LIFT + 0.1
    viewer.gui_relief.value = False
    assert layer.image.visible and np.allclose(layer.points[:, 2], scene3d.PATH_LIFT)


# ---- camera: terrain mesh, frustum -------------------------------------------------------
def test_camera_frustum_follows_the_timeline(open_viewer, camera):
    replay, scene = camera
    viewer = open_viewer(camera)
    layer = viewer.layer
    assert isinstance(layer, scene3d.CameraLayer)
    assert layer.terrain.name == "/level/terrain" and layer.frustum.name == "/level/camera"
    assert viewer.gui_panorama.visible
    pitches, yaws = scene.extras["pitches"], scene.extras["yaws"]
    for t in (0, replay.steps // 2, replay.steps):
        viewer.gui_step.value = t
        r, c = replay.positions[t]
        np.testing.assert_allclose(layer.frustum.wxyz, scene3d.frustum_wxyz(pitches[r], yaws[c]), atol=1e-6)
        start, end = layer.sight.points[0]  # the centre ray, traced in the scene's own frame
        forward = vtf.SO3(layer.frustum.wxyz).as_matrix()[:, 2]
        np.testing.assert_allclose((end - start) / np.linalg.norm(end - start), forward, atol=1e-5)
        assert np.array_equal(layer.frustum.image, scene3d.crisp(scene.views[r, c]))
        assert walked(layer.path.points) == min(t, sum(a != b for a, b in zip(replay.positions[:t], replay.positions[1:])))
    assert all(b.visible for b in layer.targets)  # the end reveals the cubes


def test_frustum_points_at_each_target_from_its_cell(camera):
    """The viewer's y flip and pose convention agree with the renderer: a target's
    cell is the view whose centre ray is closest to the cube."""
    _, scene = camera
    ex = scene.extras
    frame = scene3d.CameraFrame(tuple(ex["camera_pos"][:2]))
    cam = frame.to_viewer(ex["camera_pos"])
    half_fov = math.radians(ex["fov_deg"]) / 2
    for (r, c), cube in zip(scene.target_cells, frame.to_viewer(ex["targets_world"])):
        forward = vtf.SO3(scene3d.frustum_wxyz(ex["pitches"][r], ex["yaws"][c])).as_matrix()[:, 2]
        to_cube = (cube - cam) / np.linalg.norm(cube - cam)
        assert math.acos(np.clip(forward @ to_cube, -1, 1)) < half_fov


# ---- geometry ---------------------------------------------------------------------------
def test_rotation_to_wxyz_matches_viser():
    rng = np.random.default_rng(0)
    for _ in range(20):
        r = vtf.SO3.exp(rng.normal(size=3) * 2).as_matrix()
        q = scene3d.rotation_to_wxyz(r)
        np.testing.assert_allclose(vtf.SO3(q).as_matrix(), r, atol=1e-9)


def test_height_field_mesh_faces_up_and_spans_the_range():
    z = np.random.default_rng(0).random((200, 300)).astype(np.float32)
    for y_range in ((5.0, -5.0), (-5.0, 5.0)):
        mesh = scene3d.height_field_mesh(z, (-7.5, 7.5), y_range, res=64)
        assert mesh.vertices.shape == (64 * 64, 3) and mesh.faces.shape == (2 * 63 * 63, 3)
        a, b, c = (mesh.vertices[mesh.faces[:, k], :2] for k in range(3))
        cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        assert (cross > 0).all()
        np.testing.assert_allclose(mesh.vertices[0, :2], (-7.5, y_range[0]))
        np.testing.assert_allclose(mesh.uv[0], (0.0, 1.0))
    assert scene3d.textured_glb(mesh, np.zeros((2000, 3000, 3), np.uint8))[:4] == b"glTF"


def test_hide_targets_and_path_colours():
    image = np.full((64, 64, 3), 200, np.uint8)
    image[10:18, 20:28] = (255, 0, 0)
    hidden = scene3d.hide_targets(image)
    assert not np.all(hidden == (255, 0, 0), axis=-1).any()
    points = np.arange(12, dtype=np.float64).reshape(4, 3)
    assert walked(scene3d.path_segments(points, 2)) == 2
    colours = scene3d.path_colours(3)
    assert colours.shape == (3, 2, 3) and tuple(colours[0, 0]) == tuple(scene3d.time_colours(0.0))


# ---- memory maps, play mode, picker ------------------------------------------------------
def test_memory_panel_follows_the_step(open_viewer, gaussian):
    replay, scene = gaussian
    rng = np.random.default_rng(0)
    memory = rng.normal(size=(replay.steps + 1, 6, *replay.grid)).astype(np.float32)
    with_memory = Replay.from_dict(replay.to_dict(), memory=memory)
    viewer = open_viewer((with_memory, scene))
    assert viewer.gui_memory.visible
    first = viewer.gui_memory.image.copy()
    viewer.gui_step.value = 5
    assert viewer.gui_memory.image.shape == (replay.grid[0] * 16, replay.grid[1] * 16, 3)
    assert not np.array_equal(first, viewer.gui_memory.image)


def test_playback_clock_and_real_time(open_viewer, gaussian):
    replay, scene = gaussian
    timed = Replay.from_dict({**replay.to_dict(), "timestamps": [0.5 * (i + 1) for i in range(replay.steps)]})
    viewer = open_viewer((timed, scene))
    assert viewer.gui_real_time.visible
    viewer.gui_speed.value = 60
    viewer.play()
    assert viewer.gui_play.label == "Pause"
    deadline = time.time() + 10
    while viewer.step < 3 and time.time() < deadline:
        time.sleep(0.02)
    viewer.pause()
    assert viewer.step >= 3 and viewer.gui_play.label == "Play"
    assert viewer.step_delay() == pytest.approx(1 / 60)
    viewer.gui_real_time.value = True
    assert viewer.step_delay() == pytest.approx(0.5)


def test_researcher_plays_with_the_keyboard_actions(open_viewer, gaussian):
    replay, _ = gaussian
    viewer = open_viewer(gaussian)
    assert not viewer.act(Action.UP)  # nothing to play yet
    viewer.start_playing_yourself()
    assert viewer.live and viewer.replay.player == "human"
    start = viewer.replay.positions[0]
    assert viewer.act(Action.DOWN if start[0] == 0 else Action.UP)
    assert viewer.step == 1 and viewer.gui_step.max == 1
    assert walked(viewer.layer.path.points) == 1
    assert not any(b.visible for b in viewer.layer.targets)  # the latest step is not the end


def test_quick_key_presses_step_in_the_order_they_arrived(open_viewer, gaussian):
    """viser hands a plain callback to a thread pool, where quick presses could swap (CI saw it)."""
    import asyncio
    import inspect
    import threading

    viewer = open_viewer(gaussian)
    viewer.start_playing_yourself()
    presses = [Action.DOWN, Action.UP, Action.RIGHT, Action.LEFT, Action.INDICATE] * 8
    handlers = {a: viewer._key_handler(a) for a in set(presses)}
    assert all(inspect.iscoroutinefunction(h) for h in handlers.values())  # run on viser's loop, not its pool

    async def press_all() -> None:  # as viser's event loop calls the async handlers, one press after another
        for action in presses:
            await handlers[action](None)

    # on a thread of its own: a session's Playwright driver may already run a loop on this one
    presser = threading.Thread(target=asyncio.run, args=(press_all(),))
    presser.start()
    presser.join(timeout=10)
    deadline = time.time() + 10
    while viewer.replay.steps < len(presses) and time.time() < deadline:
        time.sleep(0.01)
    assert viewer.replay.actions == [int(a) for a in presses]



def test_close_lets_a_press_underway_finish_before_the_server_stops(open_viewer, gaussian):
    """A press still drawing after close() would write to a stopped server (viser warns, and the
    warning lands on whichever test runs next)."""
    viewer = open_viewer(gaussian)
    viewer.start_playing_yourself()
    drawn, slow = [], viewer.layer.set_positions

    def slow_draw(*args):
        time.sleep(0.3)
        slow(*args)
        drawn.append(time.monotonic())

    viewer.layer.set_positions = slow_draw
    started = viewer._keys.submit(viewer.act, Action.INDICATE)
    queued = viewer._keys.submit(viewer.act, Action.INDICATE)
    time.sleep(0.05)  # the first press is drawing
    viewer.close()
    closed = time.monotonic()
    assert started.done() and len(drawn) == 1 and drawn[0] <= closed
    assert queued.cancelled()

class FakePicker:
    def __init__(self, replays: dict[str, Replay]):
        self.replays = replays

    def list(self):
        return [(k, f"{k} · {r.env}") for k, r in self.replays.items()]

    def load(self, replay_id):
        return LoadedReplay(self.replays[replay_id])


def test_picker_switches_replays(open_viewer, gaussian, camera):
    viewer = open_viewer(gaussian, picker=FakePicker({"a": gaussian[0], "b": camera[0]}))
    assert viewer.gui_replay.options == ("a · gaussian", "b · camera")
    viewer.gui_replay.value = "b · camera"
    viewer.gui_load.value = True  # a click: buttons run their callbacks on every assignment
    assert isinstance(viewer.layer, scene3d.CameraLayer) and viewer.gui_step.max == camera[0].steps
    assert viewer.target.scene.get_handle_by_name("/level/image") is None  # nothing of the last level stays
    assert viewer.target.scene.get_handle_by_name("/level/terrain") is not None
    del viewer.picker.replays["a"]  # listed, then gone from the server
    viewer.gui_replay.value = "a · gaussian"
    viewer.gui_load.value = True
    assert "could not load" in viewer.gui_picker_status.content
    assert isinstance(viewer.layer, scene3d.CameraLayer)  # the shown replay stays


# ---- sources: files (HttpReplays runs against a real server in tests/test_http_replays.py) ----
def run_view(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="vsearch")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["view", *argv])
    return args.func(args)


def test_replay_file_exports_a_recording(tmp_path, gaussian):
    replay, _ = gaussian
    path = tmp_path / "replay.json"
    replay.save(path)
    assert json.loads(path.read_text())["env"] == "gaussian"
    out = tmp_path / "replay.viser"
    assert run_view(["--replay-file", str(path), "--export", str(out), "--port", str(free_port())]) == 0
    assert out.stat().st_size > 10_000
    html = tmp_path / "replay.html"
    assert run_view(["--replay-file", str(path), "--export", str(html), "--port", str(free_port())]) == 0
    assert "__VISER_EMBED_DATA__" in html.read_text()


def test_client_page_served_and_port_freed(gaussian):
    port = free_port()
    srv = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    try:
        viewer = ReplayViewer(srv, gaussian[0], scene=gaussian[1])
        assert srv.get_port() == port
        response = httpx.get(f"http://127.0.0.1:{port}/", timeout=10)
        assert response.status_code == 200 and "text/html" in response.headers["content-type"]
        assert "<html" in response.text.lower()
        viewer.close()
    finally:
        srv.stop()
    assert port_is_free(port)
    again = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    assert again.get_port() == port  # viser moves to the next port when one is taken
    again.stop()


# ---- one real browser: the GUI button and the hotkeys reach the viewer --------------------
CHROMIUM = "/usr/bin/chromium"


@pytest.mark.browser
def test_keyboard_play_in_chromium(server, open_viewer, gaussian, request):
    import os

    if not os.path.exists(CHROMIUM):
        pytest.skip(f"{CHROMIUM} is missing")
    p = request.getfixturevalue("playwright_driver")  # shared: the sync API cannot run twice at once
    viewer = open_viewer(gaussian)
    browser = p.chromium.launch(
        executable_path=CHROMIUM, args=["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
    )
    try:
        page = browser.new_page(viewport={"width": 960, "height": 600})
        page.goto(f"http://127.0.0.1:{server.get_port()}/")
        page.get_by_text("Play yourself").click()
        page.get_by_role("button", name="New episode on this level").click()
        deadline = time.time() + 20
        while not viewer.live and time.time() < deadline:
            time.sleep(0.05)
        assert viewer.live
        start = viewer.replay.positions[0]
        presses = [("K", Action.DOWN), ("ArrowUp", Action.UP), ("L", Action.RIGHT), ("J", Action.LEFT)]
        presses += [("I", Action.UP), ("ArrowRight", Action.RIGHT), ("ArrowLeft", Action.LEFT), ("Space", Action.INDICATE)]
        for key, _ in presses:
            page.keyboard.press(key)
        while viewer.replay.steps < len(presses) and time.time() < deadline:
            time.sleep(0.05)
    finally:
        browser.close()
    assert viewer.replay.actions == [int(a) for _, a in presses]  # in the order pressed
    moved = viewer.replay.positions[1]
    assert moved[0] == min(start[0] + 1, gaussian[0].grid[0] - 1)


def test_export_refuses_formats_it_cannot_write(tmp_path, gaussian):
    from vsearch_core.cli import CliError

    path = tmp_path / "replay.json"
    gaussian[0].save(path)
    with pytest.raises(CliError, match=r"\.viser or \.html"):
        run_view(["--replay-file", str(path), "--export", str(tmp_path / "replay.mp4"), "--port", str(free_port())])
    assert not (tmp_path / "replay.mp4").exists()


@pytest.mark.browser
def test_each_tab_gets_its_own_timeline_and_nothing_autoplays(server, gaussian, request):
    """Two Chromium tabs on one `vsearch view`: one scrubs, the other stays; the panel fits 1366×768."""
    import os

    from webui.viewer.app import ViewerHub

    if not os.path.exists(CHROMIUM):
        pytest.skip(f"{CHROMIUM} is missing")
    p = request.getfixturevalue("playwright_driver")
    hub = ViewerHub(server, gaussian[0], scene=gaussian[1])
    browser = p.chromium.launch(
        executable_path=CHROMIUM, args=["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
    )
    try:
        pages = [browser.new_page(viewport={"width": 1366, "height": 768}) for _ in range(2)]
        for page in pages:
            page.goto(f"http://127.0.0.1:{server.get_port()}/")
        deadline = time.time() + 30
        while len(hub.viewers) < 2 and time.time() < deadline:
            time.sleep(0.05)
        assert len(hub.viewers) == 2
        first, second = hub.viewers.values()
        # viser's client renders with swiftshader on the CPU: on a loaded machine its panel takes a while
        pages[0].get_by_text("Metrics").first.wait_for(timeout=60_000)
        time.sleep(1.0)  # a second of wall time: nothing may start playing by itself
        assert first.step == 0 and second.step == 0 and not first._playing and not second._playing
        first.set_step(5)
        assert second.step == 0  # the other tab's timeline did not move
        second.play()
        deadline = time.time() + 30
        while second.step < 2 and time.time() < deadline:
            time.sleep(0.02)
        second.pause()
        assert second.step >= 2 and first.step == 5 and not first._playing
        assert first.layer is not second.layer
        # the side panel needs no scrolling at 1366×768: no scrollable box in it overflows
        # (the panel's boxes animate open: on a loaded machine give the layout a few seconds to settle)
        for _ in range(20):
            overflowing = pages[0].evaluate(
                """() => [...document.querySelectorAll('*')].filter(e => {
                       const s = getComputedStyle(e);
                       return /(auto|scroll)/.test(s.overflowY) && e.scrollHeight > e.clientHeight + 2 && e.clientHeight > 0;
                   }).map(e => `${e.tagName}.${e.className} ${e.scrollHeight}>${e.clientHeight}`)"""
            )
            if not overflowing:
                break
            time.sleep(0.5)
        pages[0].screenshot(path=str(artifacts_dir() / "viewer-1366x768.png"))
        assert overflowing == [], overflowing
        pages[1].close()
        deadline = time.time() + 30
        while len(hub.viewers) > 1 and time.time() < deadline:
            time.sleep(0.05)
        assert len(hub.viewers) == 1  # a closed tab's viewer is stopped and dropped
    finally:
        browser.close()
        hub.close()


def artifacts_dir():
    from pathlib import Path

    out = Path(__file__).resolve().parents[1] / "artifacts" / "screenshots"
    out.mkdir(parents=True, exist_ok=True)
    return out

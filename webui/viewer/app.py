"""The replay viewer: one level in 3D, its replay on a timeline, memory maps and metrics.

`ReplayViewer` takes a `Replay` and a target, either a whole `viser.ViserServer` (one
shared view, as a recording needs) or one browser tab's `viser.ClientHandle`. It builds
the scene nodes (`scene3d`) and the GUI there, and moves both to a step when the timeline
moves. `ViewerHub` gives every connected tab a viewer of its own, so that two people
scrub, play and switch replays independently. A replay played by a researcher with the
keyboard grows through the same renderer, step by step, as a recorded one plays back (a
replay is data). Nothing plays until someone presses Play.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import viser

from vsearch_core.behaviour import episode_behaviour
from vsearch_core.engine import Action, SearchEngine
from vsearch_core.envs.specs import make_spec
from vsearch_core.replay import Replay
from vsearch_core.scenes.base import Scene
from vsearch_core.viz import pca_colour_maps, upscale_map

from .scene3d import CameraLayer, FlatLayer, crisp, fit_within, hide_targets

MemoryFrames = Callable[[int], "np.ndarray | None"]  # step -> RGB memory map, or None
RELIEF_PER_CELL = 0.15  # terrain relief, as a fraction of the grid's longer side
MAX_SPEED = 60
PANORAMA_PX = 640
MAX_REAL_TIME_GAP = 10.0  # seconds; a participant's long pause is shortened to this
EXPORT_FORMATS = (".viser", ".html")  # what viser's scene serializer can really write
# The arrow keys of the participant's page; I J K L too, since viser 1.1.1's viewport
# camera also turns on held arrow keys (CameraControls.tsx) and cannot be told not to.
PLAY_KEYS = {
    Action.UP: ("arrowup", "I"),
    Action.DOWN: ("arrowdown", "K"),
    Action.LEFT: ("arrowleft", "J"),
    Action.RIGHT: ("arrowright", "L"),
    Action.INDICATE: ("space",),
}


def _report_key_error(done: Future) -> None:
    if not done.cancelled() and done.exception() is not None:
        import traceback

        traceback.print_exception(done.exception())


@dataclass
class LoadedReplay:
    """A replay with its optional memory maps, as a picker hands it over."""

    replay: Replay
    memory_frames: MemoryFrames | None = None


class ReplayPicker(Protocol):
    """Where replays come from when the viewer can switch between them (a server)."""

    def list(self) -> list[tuple[str, str]]:
        """(replay id, label) pairs, newest first."""
        ...

    def load(self, replay_id: str) -> LoadedReplay: ...


def memory_frames_of(memory: np.ndarray | None, cell_px: int = 16) -> MemoryFrames | None:
    """PCA colour maps of a recorded memory [T+1, C, H, W], one basis for the episode."""
    if memory is None:
        return None
    maps = pca_colour_maps(memory)
    return lambda t: upscale_map(maps[int(np.clip(t, 0, len(maps) - 1))], cell_px)


def generate_scene(replay: Replay) -> Scene:
    """The replay's level, regenerated (levels are deterministic)."""
    return make_spec(replay.env, tuple(replay.grid)).generate(replay.level)


Target = "viser.ViserServer | viser.ClientHandle"


class ReplayViewer:
    """Shows one replay on a server or one client; `set_step` moves scene and GUI together."""

    def __init__(
        self,
        target: viser.ViserServer | viser.ClientHandle,
        replay: Replay,
        *,
        scene: Scene | None = None,
        memory_frames: MemoryFrames | None = None,
        reveal: bool = False,
        picker: ReplayPicker | None = None,
    ):
        self.target = target
        self.picker = picker
        self._lock = threading.RLock()
        self._stop = threading.Event()
        # Key presses step the episode in the order they arrived: viser runs plain callbacks on
        # a 32-thread pool, where two quick presses can race for the lock and swap.
        self._keys = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vsearch-viewer-keys")
        self._playing = False
        self._engine: SearchEngine | None = None  # set while a researcher plays
        self._scenes: dict[tuple, Scene] = {}
        self.layer: FlatLayer | CameraLayer | None = None
        target.scene.set_up_direction("+z")
        self._build_gui(reveal)
        self.load(replay, scene=scene, memory_frames=memory_frames)
        self._clock = threading.Thread(target=self._run_clock, name="vsearch-viewer-clock", daemon=True)
        self._clock.start()

    def _point_camera(self, position: tuple[float, float, float], look_at: tuple[float, float, float]) -> None:
        """The starting camera: the server's initial one, or this client's own."""
        camera = self.target.initial_camera if isinstance(self.target, viser.ViserServer) else self.target.camera
        camera.position, camera.look_at = position, look_at

    # ---- GUI ----------------------------------------------------------------------
    def _build_gui(self, reveal: bool) -> None:
        # the timeline stays on top; everything else sits in tabs, so that the panel fits
        # a 1366×768 screen without scrolling
        gui = self.target.gui
        self.gui_title = gui.add_markdown("")
        with gui.add_folder("Timeline"):
            self.gui_step = gui.add_slider("Step", min=0, max=1, step=1, initial_value=0)
            self.gui_play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY)
            self.gui_speed = gui.add_slider("Steps / s", min=1, max=MAX_SPEED, step=1, initial_value=8)
            self.gui_real_time = gui.add_checkbox(
                "Real time", initial_value=False, visible=False, hint="wait between steps as long as the player did"
            )
            self.gui_status = gui.add_markdown("")
        tabs = gui.add_tab_group()
        with tabs.add_tab("View", viser.Icon.PHOTO):
            self.gui_view = gui.add_image(np.zeros((64, 64, 3), np.uint8), label="Current view", format="png")
            self.gui_panorama = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="Panorama", format="jpeg")
            self.gui_reveal = gui.add_checkbox("Reveal targets", initial_value=reveal, hint="otherwise at the end")
            self.gui_relief = gui.add_checkbox("3D relief", initial_value=True, visible=False)
        with tabs.add_tab("Memory", viser.Icon.BRAIN):
            self.gui_memory = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="Memory (PCA)", format="png")
            self.gui_no_memory = gui.add_markdown("This player has no spatial memory map.")
        with tabs.add_tab("Metrics", viser.Icon.CHART_BAR):
            self.gui_metrics = gui.add_markdown("")
        if self.picker is not None:
            with tabs.add_tab("Replays", viser.Icon.LIST):
                self.gui_replay = gui.add_dropdown("Replay", ["(none)"])
                self.gui_refresh = gui.add_button("Refresh list", icon=viser.Icon.REFRESH)
                self.gui_load = gui.add_button("Load", icon=viser.Icon.DOWNLOAD)
                self.gui_picker_status = gui.add_markdown("")
            self._refresh_picker()

            @self.gui_refresh.on_click
            def _(_) -> None:
                self._picker_action(self._refresh_picker)

            @self.gui_load.on_click
            def _(_) -> None:
                replay_id = self._picker_ids.get(self.gui_replay.value)
                if replay_id is not None:
                    self._picker_action(lambda: self.load_from_picker(replay_id))

        with tabs.add_tab("Play yourself", viser.Icon.KEYBOARD):
            self.gui_new_episode = gui.add_button("New episode on this level", icon=viser.Icon.KEYBOARD)
            gui.add_markdown(
                "Arrow keys (or I J K L) move, Space indicates; also in the command palette (Ctrl/Cmd+K). "
                "viser's own camera also turns on held arrow keys; I J K L leave it still."
            )
        self.gui_commands: dict[tuple[Action, str], viser.CommandHandle] = {}
        for action, keys in PLAY_KEYS.items():
            for key in keys:
                command = gui.add_command(f"Play: {action.name.lower()} ({key})", hotkey=key)
                command.on_trigger(self._key_handler(action))
                self.gui_commands[action, key] = command

        @self.gui_step.on_update
        def _(_) -> None:
            self._show(int(self.gui_step.value))

        @self.gui_play.on_click
        def _(_) -> None:
            self.pause() if self._playing else self.play()

        @self.gui_reveal.on_update
        def _(_) -> None:
            self._show(self.step)

        @self.gui_relief.on_update
        def _(_) -> None:
            with self._lock:
                self.layer.set_relief(self.gui_relief.value)
                self._show(self.step)

        @self.gui_new_episode.on_click
        def _(_) -> None:
            self.start_playing_yourself()

    def _key_handler(self, action: Action) -> Callable:
        async def on_key(_) -> None:
            # async, so viser calls it on its event loop in arrival order; the one worker keeps that order
            self._keys.submit(self.act, action).add_done_callback(_report_key_error)

        return on_key

    def _picker_action(self, action: Callable[[], None]) -> None:
        """Run a picker action from the GUI; a failure (server gone, bad replay) is shown, not raised."""
        self.gui_picker_status.content = ""
        try:
            action()
        except Exception as err:  # noqa: BLE001 - any failure belongs in the panel, not a thread's traceback
            self.gui_picker_status.content = f"**could not load:** {err}"

    def _refresh_picker(self) -> None:
        entries = self.picker.list()
        self._picker_ids = {label: replay_id for replay_id, label in entries}
        self.gui_replay.options = [label for _, label in entries] or ["(none)"]

    # ---- loading ------------------------------------------------------------------
    def load_from_picker(self, replay_id: str) -> None:
        """Fetch a replay from the picker's source and show it."""
        loaded = self.picker.load(replay_id)
        self.load(loaded.replay, memory_frames=loaded.memory_frames)

    def load(self, replay: Replay, *, scene: Scene | None = None, memory_frames: MemoryFrames | None = None) -> None:
        """Show another replay; `scene`, if given, must be the replay's level (it saves generating it)."""
        with self._lock:
            self.pause()
            self._engine = None
            key = (replay.env, tuple(replay.grid), replay.level)
            if scene is None:
                scene = self._scenes.get(key) or generate_scene(replay)
            self._scenes = {key: scene}  # keep only the level on show: a camera level holds ~20 MB
            self.replay, self.scene = replay, scene
            self.memory_frames = memory_frames if memory_frames is not None else memory_frames_of(replay.memory)
            self.target.scene.remove_by_name("/level")
            if replay.env == "camera":
                self.layer = CameraLayer(self.target.scene, scene, replay.positions, replay.found_steps)
                self._hidden_panorama = dataclasses.replace(scene, image=hide_targets(scene.image))
                self._point_camera((-3.0, 3.0, 3.0), (0.0, 0.0, 0.5))
            else:
                relief = RELIEF_PER_CELL * max(scene.grid) if "height" in scene.extras else 0.0
                self.layer = FlatLayer(self.target.scene, scene, replay.positions, replay.found_steps, relief=relief)
                side = max(scene.grid)
                self._point_camera((0.0, -0.9 * side, 0.9 * side), (0.0, 0.0, 0.0))
            self.gui_relief.visible = relief_possible = isinstance(self.layer, FlatLayer) and self.layer.relief_mesh is not None
            if relief_possible:
                self.layer.set_relief(self.gui_relief.value)
            self.gui_memory.visible = self.memory_frames is not None
            self.gui_no_memory.visible = self.memory_frames is None
            self.gui_real_time.visible = bool(replay.timestamps) and len(replay.timestamps) == replay.steps
            self.gui_panorama.visible = replay.env == "camera"
            self.gui_title.content = (
                f"**{replay.env}** {replay.grid[0]}×{replay.grid[1]} · level {replay.level} · "
                f"{replay.player} `{replay.agent}`"
            )
            self.gui_metrics.content = metrics_markdown(replay)
            self.gui_step.max = max(replay.steps, 1)
            self.gui_step.value = 0
            self._show(0)

    @property
    def step(self) -> int:
        return int(self.gui_step.value)

    @property
    def live(self) -> bool:
        """A researcher is playing an unfinished episode."""
        return self._engine is not None and not bool(self._engine.done[0])

    def set_step(self, t: int) -> None:
        """Move the timeline (and with it the scene and panels) to step t."""
        self.gui_step.value = int(np.clip(t, 0, self.replay.steps))
        self._show(self.step)  # the slider skips its callback when the value is unchanged

    def _show(self, t: int) -> None:
        with self._lock:
            replay, layer = self.replay, self.layer
            t = int(np.clip(t, 0, replay.steps))
            layer.show_step(t)
            at_end = t >= replay.steps and replay.steps > 0 and not self.live
            layer.show_targets(self.gui_reveal.value or at_end)
            self.gui_view.image = crisp(layer.current_view(t), 192)
            if self.memory_frames is not None:
                frame = self.memory_frames(t)
                if frame is not None:
                    self.gui_memory.image = frame
            if replay.env == "camera":
                from vsearch_core.scenes.camera import panorama_outline

                source = self.scene if (self.gui_reveal.value or at_end) else self._hidden_panorama
                # a panel is ~300 px wide: the full 1440 px panorama per step would flood the client
                self.gui_panorama.image = fit_within(panorama_outline(source, replay.positions[t]), PANORAMA_PX)
            found = sum(1 for s in replay.found_steps if s <= t)
            self.gui_status.content = (
                f"step {t} / {replay.steps} · cell {tuple(replay.positions[t])} · "
                f"found {found} / {len(replay.target_cells)}" + (" · **your turn**" if self.live else "")
            )

    # ---- playback -----------------------------------------------------------------
    def play(self) -> None:
        if self.step >= self.replay.steps:
            self.set_step(0)
        self._playing = True
        self.gui_play.label, self.gui_play.icon = "Pause", viser.Icon.PLAYER_PAUSE

    def pause(self) -> None:
        self._playing = False
        self.gui_play.label, self.gui_play.icon = "Play", viser.Icon.PLAYER_PLAY

    def step_delay(self) -> float:
        """Seconds from this step to the next while playing: the speed control's, or the recorded gap in real time."""
        stamps, t = self.replay.timestamps, self.step
        if self.gui_real_time.value and self.gui_real_time.visible and stamps and t < len(stamps):
            return float(np.clip(stamps[t] - (stamps[t - 1] if t > 0 else 0.0), 0.0, MAX_REAL_TIME_GAP))
        return 1.0 / float(self.gui_speed.value)

    def _run_clock(self) -> None:
        while not self._stop.wait(self.step_delay() if self._playing else 0.05):
            if not self._playing:
                continue
            if self.step >= self.replay.steps:
                self.pause()
            else:
                self.set_step(self.step + 1)

    # ---- a researcher plays ---------------------------------------------------------
    def start_playing_yourself(self) -> None:
        """A fresh episode on this level, played with the arrow keys and Space."""
        with self._lock:
            spec = make_spec(self.replay.env, tuple(self.replay.grid))
            engine = SearchEngine(spec, 1, pool_capacity=1)
            _, position = engine.reset(levels=[self.replay.level])
            replay = Replay(
                env=spec.name,
                grid=spec.grid,
                level=self.replay.level,
                player="human",
                agent="researcher",
                actions=[],
                positions=[tuple(int(v) for v in position[0])],
                found_steps=[],
                target_cells=[tuple(int(v) for v in c) for c in engine.targets[0]],
            )
            self.load(replay)
            self._engine = engine
            self._show(0)

    def act(self, action: Action | int) -> bool:
        """One researcher step; False when no episode is being played."""
        with self._lock:
            if not self.live:
                return False
            result = self._engine.step(np.array([int(action)]))
            replay = self.replay
            replay.actions.append(int(action))
            replay.positions.append(tuple(int(v) for v in result.position[0]))
            replay.found_steps.extend([replay.steps] * int(result.found_now[0]))
            self.layer.set_positions(replay.positions, replay.found_steps)
            self.gui_step.max = max(replay.steps, 1)
            if self._engine.done[0]:
                self.gui_metrics.content = metrics_markdown(replay)
            self.set_step(replay.steps)
            return True

    # ---- recording and shutdown ---------------------------------------------------
    def export(self, path: str | Path, fps: float = 10.0) -> int:
        """Save the whole replay as a static viser recording: `.viser`, or `.html` (self-contained).

        Returns the number of bytes written.
        """
        path = Path(path)
        if path.suffix not in EXPORT_FORMATS:
            raise ValueError(f"cannot export {path.name}: the viewer writes {' or '.join(EXPORT_FORMATS)} recordings only")
        if not isinstance(self.target, viser.ViserServer):
            raise TypeError("a recording is made from a server-wide viewer, not one client's")
        with self._lock:
            self.pause()
            self.set_step(0)
            serializer = self.target.get_scene_serializer()
            for t in range(1, self.replay.steps + 1):
                serializer.insert_sleep(1.0 / fps)
                self.set_step(t)
            serializer.insert_sleep(2.0)  # hold the last frame, targets revealed
            data = serializer.as_html().encode() if path.suffix == ".html" else serializer.serialize()
        path.write_bytes(data)
        return len(data)

    def close(self) -> None:
        """Stop the playback clock and the key presses (the caller stops the server).

        A press underway finishes first and queued ones are dropped: a press still drawing
        after the caller stops the server would write to a closed connection (viser warns)."""
        self._stop.set()
        self._clock.join(timeout=2.0)
        self._keys.shutdown(wait=True, cancel_futures=True)


class ViewerHub:
    """A `ReplayViewer` per browser tab: its own scene, timeline, GUI and replay choice.

    The level's scene is generated once and shared; a tab's viewer is built when it
    connects and stopped when it leaves.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        replay: Replay,
        *,
        scene: Scene | None = None,
        memory_frames: MemoryFrames | None = None,
        reveal: bool = False,
        picker: ReplayPicker | None = None,
    ):
        self.server = server
        self.replay = replay
        self.scene = scene if scene is not None else generate_scene(replay)
        self._options = {"memory_frames": memory_frames, "reveal": reveal, "picker": picker}
        self._lock = threading.Lock()
        self.viewers: dict[int, ReplayViewer] = {}
        server.on_client_connect(self._connect)
        server.on_client_disconnect(self._disconnect)

    def _connect(self, client: viser.ClientHandle) -> None:
        viewer = ReplayViewer(client, self.replay, scene=self.scene, **self._options)
        with self._lock:
            self.viewers[client.client_id] = viewer

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            viewer = self.viewers.pop(client.client_id, None)
        if viewer is not None:
            viewer.close()

    def close(self) -> None:
        with self._lock:
            viewers, self.viewers = list(self.viewers.values()), {}
        for viewer in viewers:
            viewer.close()


def serve_until_interrupted(server: viser.ViserServer, viewer: ReplayViewer | ViewerHub) -> None:
    """Keep serving until Ctrl-C, then stop the viewers' clocks and the server."""
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.close()
        server.stop()


def metrics_markdown(replay: Replay) -> str:
    """The episode's metrics (docs/RULES.md §4 terms) as a markdown table."""
    m = replay.metrics()
    b = episode_behaviour(replay)
    rows = [
        ("steps", m["steps"]),
        ("success", "yes" if m["success"] else "no"),
        ("found", f"{m['found']} / {len(replay.target_cells)}"),
        ("shortest", m["shortest"]),
        ("SPL term", f"{m['spl']:.3f}"),
        ("revisits", f"{b.revisits} of {b.moves - b.blocked} moves"),
        ("cells visited", b.cells_visited),
        ("targets left unfound", f"{b.passed_over} of {b.target_cells}"),
        ("version", replay.version),
    ]
    if replay.seed is not None:
        rows.append(("seed", replay.seed))
    return "| metric | value |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows)

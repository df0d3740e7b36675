"""Geometry for the viewer: world frames, height-field meshes, paths and camera poses.

Pure numpy (plus trimesh for the GLB of a textured mesh), so everything here can be
tested without a viser server. Two world frames:

- `FlatFrame` (gaussian, terrain): one grid cell is one viewer unit, the scene lies
  in the z = 0 plane centred on the origin, rows run towards -y (the image's top
  row is at +y), and the terrain's height in [0, 1] rises `relief` units.
- `CameraFrame` (camera): the scene's world units scaled by `scale`, centred on the
  camera's foot. The camera scene's world is left-handed (x along columns, y along
  rows, z up, yaw from +x towards +y is a right turn), so the viewer flips y to
  get viser's right-handed frame; yaw then turns clockwise seen from above.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass

import cv2
import numpy as np
import viser.transforms as vtf

from vsearch_core.scenes.base import TARGET_RGB

MESH_RES = 128  # vertices per side of a height-field mesh
TEXTURE_PX = 1024  # largest side of a mesh texture


# ---- frames ---------------------------------------------------------------------------
@dataclass(frozen=True)
class FlatFrame:
    """Viewer coordinates of a 2D scene of `grid` cells; `relief` lifts height 1 (terrain)."""

    grid: tuple[int, int]
    relief: float = 0.0

    @property
    def size(self) -> tuple[float, float]:
        """(width, height) of the scene plane in viewer units."""
        return float(self.grid[1]), float(self.grid[0])

    def cell_xy(self, cells: np.ndarray) -> np.ndarray:
        """Centres (x, y) [N, 2] of cells (row, col) [N, 2]."""
        cells = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        h, w = self.grid
        return np.stack([cells[:, 1] + 0.5 - w / 2, h / 2 - (cells[:, 0] + 0.5)], axis=1)

    def cell_outline(self, cell: tuple[int, int] | np.ndarray, z: float, inset: float = 0.04) -> np.ndarray:
        """The four edges [4, 2, 3] of a cell's square, at height z."""
        x, y = self.cell_xy(np.asarray(cell))[0]
        half = 0.5 - inset
        corners = np.array([[x - half, y - half], [x + half, y - half], [x + half, y + half], [x - half, y + half]])
        corners = np.concatenate([corners, np.full((4, 1), z)], axis=1)
        return np.stack([corners, np.roll(corners, -1, axis=0)], axis=1)


@dataclass(frozen=True)
class CameraFrame:
    """Viewer coordinates of the camera scene; `origin` is the camera's (x, y) in scene units."""

    origin: tuple[float, float]
    scale: float = 1.0 / 64.0

    def to_viewer(self, points: np.ndarray) -> np.ndarray:
        """Scene points (x, y, z) [..., 3] as viewer points [..., 3]."""
        p = np.asarray(points, dtype=np.float64)
        out = np.empty_like(p)
        out[..., 0] = (p[..., 0] - self.origin[0]) * self.scale
        out[..., 1] = -(p[..., 1] - self.origin[1]) * self.scale
        out[..., 2] = p[..., 2] * self.scale
        return out


def view_direction(pitch: np.ndarray | float, yaw: np.ndarray | float) -> np.ndarray:
    """Unit view directions [..., 3] in the viewer's (y-flipped) frame."""
    pitch, yaw = np.broadcast_arrays(np.asarray(pitch, np.float64), np.asarray(yaw, np.float64))
    cp = np.cos(pitch)
    return np.stack([cp * np.cos(yaw), -cp * np.sin(yaw), np.sin(pitch)], axis=-1)


def frustum_wxyz(pitch: float, yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of a viser frustum (OpenCV: +z forward, +x right, +y down)
    looking along (pitch, yaw) with no roll."""
    forward = view_direction(pitch, yaw)
    right = np.array([-math.sin(yaw), -math.cos(yaw), 0.0])  # the scene's right (-sin, cos, 0), y flipped
    down = np.cross(forward, right)
    return rotation_to_wxyz(np.stack([right, down, forward], axis=1))


def rotation_to_wxyz(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix, with w >= 0 (viser's own transforms)."""
    q = np.asarray(vtf.SO3.from_matrix(np.asarray(r, dtype=np.float64)).wxyz, dtype=np.float64)
    return q if q[0] >= 0 else -q


# ---- height fields --------------------------------------------------------------------
@dataclass(frozen=True)
class HeightMesh:
    """A regular triangle grid: vertices [V, 3], faces [F, 3] (counter-clockwise seen
    from +z) and texture coordinates [V, 2] with v = 1 on the image's top row."""

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray


def height_field_mesh(
    z: np.ndarray, x_range: tuple[float, float], y_range: tuple[float, float], res: int = MESH_RES
) -> HeightMesh:
    """A res×res mesh of the height image `z` (already in viewer units).

    Image column 0 maps to `x_range[0]` and the last to `x_range[1]`; row 0 to
    `y_range[0]` and the last row to `y_range[1]`. The image is area-averaged down.
    """
    z = np.asarray(z, dtype=np.float32)
    rows = min(res, z.shape[0])
    cols = min(res, z.shape[1])
    small = cv2.resize(z, (cols, rows), interpolation=cv2.INTER_AREA)
    xs = np.linspace(x_range[0], x_range[1], cols)
    ys = np.linspace(y_range[0], y_range[1], rows)
    gx, gy = np.meshgrid(xs, ys)
    vertices = np.stack([gx, gy, small], axis=-1).reshape(-1, 3)
    u, v = np.meshgrid(np.linspace(0.0, 1.0, cols), np.linspace(1.0, 0.0, rows))
    uv = np.stack([u, v], axis=-1).reshape(-1, 2)

    idx = np.arange(rows * cols).reshape(rows, cols)
    tl, tr = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    bl, br = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    faces = np.concatenate([np.stack([tl, bl, tr], 1), np.stack([tr, bl, br], 1)])
    a, b, c = (vertices[faces[0, k], :2] for k in range(3))
    if (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) < 0:
        faces = faces[:, ::-1]  # keep the upper side the front side whatever the axes' signs
    return HeightMesh(vertices.astype(np.float32), np.ascontiguousarray(faces, dtype=np.uint32), uv.astype(np.float32))


def textured_glb(mesh: HeightMesh, texture: np.ndarray) -> bytes:
    """The mesh with an RGB texture as GLB bytes (for `scene.add_glb`)."""
    import trimesh
    from PIL import Image

    texture = fit_within(texture)
    material = trimesh.visual.material.PBRMaterial(
        baseColorTexture=Image.fromarray(texture), metallicFactor=0.0, roughnessFactor=1.0, doubleSided=True
    )
    visual = trimesh.visual.TextureVisuals(uv=mesh.uv, material=material)
    tri = trimesh.Trimesh(vertices=mesh.vertices, faces=mesh.faces, visual=visual, process=False)
    with io.BytesIO() as buf:
        tri.export(buf, file_type="glb")
        return buf.getvalue()


def fit_within(image: np.ndarray, px: int = TEXTURE_PX) -> np.ndarray:
    """The RGB image area-averaged down so that its longer side is at most `px`."""
    image = np.ascontiguousarray(image[..., :3], dtype=np.uint8)
    side = max(image.shape[:2])
    if side <= px:
        return image
    f = px / side
    return cv2.resize(image, (round(image.shape[1] * f), round(image.shape[0] * f)), interpolation=cv2.INTER_AREA)


def sample_height(z: np.ndarray, xy_px: np.ndarray) -> np.ndarray:
    """Bilinear samples of the height image `z` at pixel coordinates (x, y) [N, 2]."""
    xy = np.asarray(xy_px, dtype=np.float32).reshape(-1, 1, 2)
    out = cv2.remap(np.asarray(z, np.float32), xy[..., 0], xy[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(-1).astype(np.float64)


def ground_hit(height: np.ndarray, origin: np.ndarray, direction: np.ndarray, step: float = 2.0) -> np.ndarray:
    """Where a ray from `origin` along `direction` (scene units, x = column, y = row)
    first meets the height field, or where it leaves the field; [3]."""
    n_rows, n_cols = height.shape
    ts = np.arange(step, 2.0 * max(n_rows, n_cols), step)
    points = origin[None, :] + ts[:, None] * direction[None, :]
    inside = (points[:, 0] >= 0) & (points[:, 0] <= n_cols - 1) & (points[:, 1] >= 0) & (points[:, 1] <= n_rows - 1)
    points = points[: int(np.argmin(inside)) if not inside.all() else len(points)]  # up to the field's edge
    if len(points) == 0:
        return origin.copy()
    below = np.flatnonzero(points[:, 2] <= sample_height(height, points[:, :2]))
    return points[below[0]] if below.size else points[-1]


def hide_targets(image: np.ndarray) -> np.ndarray:
    """A copy of a scene image with the red target pixels painted over from their surroundings.

    Every scene draws its targets in the exact `TARGET_RGB`, which no palette uses,
    so the mask is exact; the viewer keeps targets hidden until they are revealed.
    """
    mask = np.all(image == np.array(TARGET_RGB, dtype=image.dtype), axis=-1).astype(np.uint8)
    if not mask.any():
        return image.copy()
    mask = cv2.dilate(mask, np.ones((3, 3), np.uint8))  # anti-aliased edges too
    return cv2.inpaint(np.ascontiguousarray(image), mask, 3, cv2.INPAINT_TELEA)


# ---- paths ----------------------------------------------------------------------------
def time_colours(fraction: np.ndarray) -> np.ndarray:
    """uint8 RGB [..., 3] for times in [0, 1]: viridis, dark purple early and yellow late."""
    from matplotlib import colormaps

    rgba = colormaps["viridis"](np.clip(np.asarray(fraction, dtype=np.float64), 0.0, 1.0))
    return (np.asarray(rgba)[..., :3] * 255).round().astype(np.uint8)


def path_segments(points: np.ndarray, upto: int) -> np.ndarray:
    """Segments [max(T, 1), 2, 3] of the path `points` [T+1, 3], walked up to step `upto`.

    The array always holds every step, so that moving the timeline changes only the
    points and never the segment count (a mismatch with the colours would not draw):
    steps not yet taken are folded into zero-length segments at the start.
    """
    points = np.asarray(points, dtype=np.float32)
    if len(points) < 2:
        return np.stack([points[:1], points[:1]], axis=1)
    seg = np.stack([points[:-1], points[1:]], axis=1)
    seg[int(np.clip(upto, 0, len(seg))) :] = points[0]
    return seg


def path_colours(steps: int) -> np.ndarray:
    """Colours [max(steps, 1), 2, 3] of a path's segments; the scale spans the whole episode."""
    n = max(int(steps), 1)
    edges = np.arange(n + 1, dtype=np.float64) / n
    return time_colours(np.stack([edges[:-1], edges[1:]], axis=1))


# ---- scene layers: the viser nodes of one replayed level ------------------------------
ROOT = "/level"
PATH_LIFT = 0.06  # path and outline float this far above the surface (flat frame units)
OUTLINE_RGB = (255, 230, 0)
START_RGB = (0, 200, 0)
FOUND_RGB = (255, 215, 0)
VIEW_PX = 256  # views are upscaled (nearest) before texturing, so that they stay crisp


def crisp(view: np.ndarray, px: int = VIEW_PX) -> np.ndarray:
    """A nearest-neighbour upscale of a small image to `px` on its longer side."""
    f = max(1, px // max(view.shape[:2]))
    return cv2.resize(view, None, fx=f, fy=f, interpolation=cv2.INTER_NEAREST)


class _PathLayer:
    """What every layer shares: the time-coloured path and the found markers along it."""

    PATH_THICKNESS = 0.06
    MARKER_RADIUS = 0.16

    scene_api: object
    points: np.ndarray  # [T+1, 3] viewer points of the path
    cells: np.ndarray  # [T+1, 2] cells of the path

    def _draw_path(self, found_steps) -> None:
        """(Re)create the path and found markers after `points` changed length."""
        steps = len(self.points) - 1
        self.path = self.scene_api.add_line_segments(
            f"{ROOT}/path", path_segments(self.points, 0), path_colours(steps), thickness=self.PATH_THICKNESS
        )
        for marker in getattr(self, "found", []):
            marker.remove()
        self.found_steps = list(found_steps)
        self.found = [
            self.scene_api.add_icosphere(
                f"{ROOT}/found/{k}", self.MARKER_RADIUS, FOUND_RGB, position=self.points[min(s, steps)], visible=False
            )
            for k, s in enumerate(self.found_steps)
        ]

    def _show_path(self, t: int) -> None:
        self.path.points = path_segments(self.points, t)
        for marker, s in zip(self.found, self.found_steps):
            marker.visible = t >= s

    def current_view(self, t: int) -> np.ndarray:
        r, c = self.cells[int(np.clip(t, 0, len(self.cells) - 1))]
        return self.scene.views[r, c]


class FlatLayer(_PathLayer):
    """Gaussian and terrain: the scene as an image plane (and, for terrain, a relief
    mesh), the path as time-coloured segments, the current cell outlined."""

    def __init__(self, scene_api, scene, positions, found_steps, *, relief: float = 0.0):
        self.scene_api = scene_api
        self.scene = scene
        self.frame = FlatFrame(scene.grid, relief)
        self.height = scene.extras.get("height") if relief > 0 else None
        self.hidden_image = hide_targets(scene.image)
        self._targets_shown = False
        w, h = self.frame.size
        border = np.array([[-w / 2, -h / 2, 0], [w / 2, -h / 2, 0], [w / 2, h / 2, 0], [-w / 2, h / 2, 0]])
        self.border = scene_api.add_line_segments(
            f"{ROOT}/border", np.stack([border, np.roll(border, -1, axis=0)], axis=1), (90, 90, 90), thickness=0.03
        )
        self.image = scene_api.add_image(f"{ROOT}/image", self.hidden_image, w, h, format="png")
        self.relief_mesh = None
        if self.height is not None:
            mesh = height_field_mesh(self._surface_z(self.height), (-w / 2, w / 2), (h / 2, -h / 2))
            self.relief_mesh = scene_api.add_glb(f"{ROOT}/relief", textured_glb(mesh, self.hidden_image))
            self.image.visible = False
        self.outline = scene_api.add_line_segments(
            f"{ROOT}/current", self.frame.cell_outline(positions[0], PATH_LIFT), OUTLINE_RGB, thickness=0.05
        )
        self.start = scene_api.add_icosphere(f"{ROOT}/start", 0.12, START_RGB)
        self.targets = [
            scene_api.add_box(f"{ROOT}/targets/{k}", (255, 0, 0), (0.2, 0.2, 0.2), visible=False)
            for k in range(len(scene.target_cells))
        ]
        self.set_positions(positions, found_steps)

    @property
    def relief_on(self) -> bool:
        return self.relief_mesh is not None and self.relief_mesh.visible

    def _surface_z(self, height: np.ndarray) -> np.ndarray:
        from vsearch_core.scenes.palette import WATER_LINE

        return np.maximum(height, WATER_LINE) * self.frame.relief  # the sea is flat

    def _z_at_px(self, xy_px: np.ndarray) -> np.ndarray:
        if not self.relief_on:
            return np.zeros(len(xy_px))
        return sample_height(self._surface_z(self.height), xy_px)

    def _px_to_xy(self, xy_px: np.ndarray) -> np.ndarray:
        img_h, img_w = self.scene.image.shape[:2]
        w, h = self.frame.size
        return np.stack([xy_px[:, 0] / img_w * w - w / 2, h / 2 - xy_px[:, 1] / img_h * h], axis=1)

    def set_positions(self, positions, found_steps) -> None:
        """Take a (possibly longer) path, or the same one after the relief changed."""
        self.cells = np.asarray(positions, np.int64).reshape(-1, 2)
        img_h, img_w = self.scene.image.shape[:2]
        h, w = self.frame.grid
        cell_px = (self.cells[:, ::-1] + 0.5) * np.array([img_w / w, img_h / h])
        z = self._z_at_px(cell_px) + PATH_LIFT
        self.points = np.concatenate([self.frame.cell_xy(self.cells), z[:, None]], axis=1)
        self._draw_path(found_steps)
        self.start.position = self.points[0]
        px = self.scene.extras.get("target_px")
        target_px = (
            np.asarray(px, np.float64)[:, ::-1] + 0.5
            if px is not None
            else (np.asarray(self.scene.target_cells, np.float64)[:, ::-1] + 0.5) * np.array([img_w / w, img_h / h])
        )
        for box, xy, z in zip(self.targets, self._px_to_xy(target_px), self._z_at_px(target_px)):
            box.position = (xy[0], xy[1], z + 0.1)

    def set_relief(self, on: bool) -> None:
        if self.relief_mesh is None:
            return
        self.relief_mesh.visible = on
        self.image.visible = not on
        self.set_positions(self.cells, self.found_steps)

    def show_step(self, t: int) -> None:
        t = int(np.clip(t, 0, len(self.points) - 1))
        self._show_path(t)
        self.outline.points = self.frame.cell_outline(self.cells[t], float(self.points[t, 2]))

    def show_targets(self, visible: bool) -> None:
        if visible == self._targets_shown:
            return  # re-sending the image texture every step would be slow
        self._targets_shown = visible
        self.image.image = self.scene.image if visible else self.hidden_image
        for box in self.targets:
            box.visible = visible


class CameraLayer(_PathLayer):
    """Camera: the island as a textured height-field mesh, the camera as a frustum at the
    centre showing its current view, its path as a time-coloured trail of view
    directions on a sphere around it, and the cubes once revealed."""

    TRAIL_RADIUS = 1.5  # viewer units from the camera
    FRUSTUM_SCALE = 0.5
    PATH_THICKNESS = 0.03
    MARKER_RADIUS = 0.05

    def __init__(self, scene_api, scene, positions, found_steps):
        from vsearch_core.scenes.palette import colour

        ex = scene.extras
        self.scene_api = scene_api
        self.scene = scene
        cam = np.asarray(ex["camera_pos"], np.float64)
        self.frame = CameraFrame((float(cam[0]), float(cam[1])))
        self.camera = self.frame.to_viewer(cam)
        self.pitches, self.yaws = np.asarray(ex["pitches"]), np.asarray(ex["yaws"])
        height = np.asarray(ex["height"], np.float32)
        n = height.shape[0]
        (x0, y0, _), (x1, y1, _) = self.frame.to_viewer(np.array([[0.0, 0.0, 0.0], [n - 1.0, n - 1.0, 0.0]]))
        mesh = height_field_mesh(height * self.frame.scale, (x0, x1), (y0, y1))
        texture = colour(height / np.float32(ex["vertical_scale"]))
        self.terrain = scene_api.add_glb(f"{ROOT}/terrain", textured_glb(mesh, texture))
        side = float(ex["cube_side"]) * self.frame.scale
        self.targets = [
            scene_api.add_box(f"{ROOT}/targets/{k}", (255, 0, 0), (side, side, side), position=p, visible=False)
            for k, p in enumerate(self.frame.to_viewer(np.asarray(ex["targets_world"])))
        ]
        self.fov = math.radians(float(ex["fov_deg"]))
        cell = np.asarray(positions[0])
        self.frustum = scene_api.add_camera_frustum(
            f"{ROOT}/camera",
            fov=self.fov,
            aspect=1.0,
            scale=self.FRUSTUM_SCALE,
            color=OUTLINE_RGB,
            image=crisp(scene.views[cell[0], cell[1]]),
            wxyz=frustum_wxyz(self.pitches[cell[0]], self.yaws[cell[1]]),
            position=self.camera,
        )
        self.base = scene_api.add_icosphere(f"{ROOT}/camera_base", 0.04, (40, 40, 40), position=self.camera)
        self.height, self.camera_scene = height, cam
        self.sight = scene_api.add_line_segments(f"{ROOT}/sight", self._sight_line(cell), OUTLINE_RGB, thickness=0.02)
        self.start = scene_api.add_icosphere(f"{ROOT}/start", 0.04, START_RGB)
        self.set_positions(positions, found_steps)

    def set_positions(self, positions, found_steps) -> None:
        self.cells = np.asarray(positions, np.int64).reshape(-1, 2)
        dirs = view_direction(self.pitches[self.cells[:, 0]], self.yaws[self.cells[:, 1]])
        self.points = self.camera + self.TRAIL_RADIUS * dirs
        self._draw_path(found_steps)
        self.start.position = self.points[0]

    def show_step(self, t: int) -> None:
        t = int(np.clip(t, 0, len(self.cells) - 1))
        r, c = self.cells[t]
        self.frustum.wxyz = frustum_wxyz(self.pitches[r], self.yaws[c])
        self.frustum.image = crisp(self.scene.views[r, c])
        self.sight.points = self._sight_line((r, c))
        self._show_path(t)

    def _sight_line(self, cell) -> np.ndarray:
        """The view's centre ray, from the camera to the ground it looks at, [1, 2, 3]."""
        pitch, yaw = self.pitches[cell[0]], self.yaws[cell[1]]
        direction = np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
        hit = ground_hit(self.height, self.camera_scene, direction)
        return self.frame.to_viewer(np.stack([self.camera_scene, hit]))[None]

    def show_targets(self, visible: bool) -> None:
        for box in self.targets:
            box.visible = visible

    def set_relief(self, on: bool) -> None:  # the camera's terrain is always 3D
        pass

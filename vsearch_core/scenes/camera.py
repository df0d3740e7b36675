"""The camera scene (thesis 3.2.4): a pan-tilt camera at the centre of a 3D island.

World frame: `x` runs along the height field's columns, `y` along its rows and `z`
up, one unit per height-field pixel; the ground height at (x, y) is
`extras["height"][y, x]`. Yaw is measured from +x towards +y (so, seen from above
with rows running down, increasing yaw turns clockwise, i.e. to the camera's right),
pitch from the horizontal plane, negative looking down.

Rendering: the camera only rotates, so each level ray-marches the terrain once into
an equirectangular colour + depth panorama (a vectorised "voxel space" column
march), then resamples all 200 pinhole views from it with `cv2.remap`. The red
cubes are intersected analytically (slab test) with every view ray that can see
them and composited against the terrain depth, so they are exact in every view.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

from vsearch_core.scenes import palette
from vsearch_core.scenes.base import NUM_TARGETS, TARGET_RGB, VIEW, Scene, draw_start, level_rng
from vsearch_core.scenes.terrain import terrain_height

FIELD = 1024  # height-field side in pixels (= world units)
GAMMA_RANGE = (0.5, 3.0)
VERTICAL_SCALE = 32.0  # world height of normalised height 1
CAMERA_HEIGHT = 64.0
FOV_DEG = 45.0
SKY_RGB = (191, 191, 255)
PITCH_SPAN = math.pi / 2 - 0.1  # pitch index i looks down by (i / H) * PITCH_SPAN
CUBE_SIDE = 12.0
CUBE_LIFT = 12.0  # cube centre above the ground
CUBE_HALF_DIAGONAL = CUBE_SIDE * math.sqrt(3) / 2
MIN_VISIBLE_PX = 4  # a target must show this many of its own pixels in its cell's view
MAX_REDRAWS = 200  # target redraws per terrain before the terrain itself is redrawn
MAX_TERRAINS = 20

PANO_PX_PER_DEG = 4
PANO_TOP = math.radians(22.5)  # the highest pitch any view pixel sees
PANO_BOTTOM = -math.pi / 2
PANO_W = 360 * PANO_PX_PER_DEG
PANO_H = round(math.degrees(PANO_TOP - PANO_BOTTOM) * PANO_PX_PER_DEG)
PANO_PAD = 2  # wrapped columns on each side so that bilinear sampling crosses yaw 0
PANO_STEP = math.radians(1.0 / PANO_PX_PER_DEG)
SKY_DEPTH = 1e6
HAZE_DISTANCE = 2500.0  # terrain colour fades towards the sky with exp(-t / HAZE_DISTANCE)
SUN = np.array([-0.45, -0.55, 0.70])  # light direction (towards the sun), normalised below
SUN = SUN / np.linalg.norm(SUN)
SHADE_RELIEF = 6.0  # slope exaggeration for the shading only (see _texture)
SHADE_LEVELS = 64
SHADE_RANGE = (0.3, 1.2)
OUTLINE_RGB = (255, 255, 0)

_CAMERA = np.array([(FIELD - 1) / 2, (FIELD - 1) / 2, CAMERA_HEIGHT])


def view_angles(grid: tuple[int, int] = (10, 20)) -> tuple[np.ndarray, np.ndarray]:
    """The view-centre (pitches[H], yaws[W]) in radians of the pan-tilt grid.

    Pitch index i gives `-(i / H) * (π/2 - 0.1)` (0 is level; with H = 10, index 9 is
    about -76°), yaw index j gives `2πj / W`.
    """
    h, w = grid
    pitches = -(np.arange(h) / h) * PITCH_SPAN
    yaws = 2.0 * np.pi * np.arange(w) / w
    return pitches, yaws


def _direction(pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Unit direction vectors [..., 3] for broadcast pitch and yaw arrays."""
    cp = np.cos(pitch)
    return np.stack(np.broadcast_arrays(cp * np.cos(yaw), cp * np.sin(yaw), np.sin(pitch)), axis=-1)


def _pixel_rays(pitch: float, yaw: float, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Unit rays [..., 3] through view pixel centres (rows, cols) of the pinhole camera at (pitch, yaw)."""
    forward = _direction(np.float64(pitch), np.float64(yaw))
    right = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    up = np.cross(forward, right)
    focal = 1.0 / math.tan(math.radians(FOV_DEG) / 2)
    u = (cols + 0.5) / (VIEW / 2) - 1.0
    v = 1.0 - (rows + 0.5) / (VIEW / 2)
    rays = focal * forward + u[..., None] * right + v[..., None] * up
    return rays / np.linalg.norm(rays, axis=-1, keepdims=True)


@functools.lru_cache(maxsize=4)
def _view_geometry(grid: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-grid constants: view rays [H, W, 64, 64, 3], their panorama map (x, y) as
    [64H, 64W] mosaics, and the view-centre directions [H, W, 3]."""
    pitches, yaws = view_angles(grid)
    rows, cols = np.meshgrid(np.arange(VIEW, dtype=np.float64), np.arange(VIEW, dtype=np.float64), indexing="ij")
    rays = np.stack([np.stack([_pixel_rays(p, y, rows, cols) for y in yaws]) for p in pitches])
    map_x, map_y = _pano_coords(rays)
    centres = _direction(pitches[:, None], yaws[None, :])
    rays.setflags(write=False)
    centres.setflags(write=False)
    return rays, _mosaic(map_x + PANO_PAD), _mosaic(map_y), centres


def _mosaic(per_view: np.ndarray) -> np.ndarray:
    """Lay a per-view-pixel array [H, W, 64, 64] out as one float32 [64H, 64W] image for cv2.remap."""
    h, w = per_view.shape[:2]
    return np.ascontiguousarray(per_view.transpose(0, 2, 1, 3).reshape(h * VIEW, w * VIEW), dtype=np.float32)


def _pano_coords(rays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Panorama pixel coordinates (x, y) of unit rays; x in [-0.5, PANO_W - 0.5), unpadded."""
    yaw = np.mod(np.arctan2(rays[..., 1], rays[..., 0]), 2.0 * np.pi)
    pitch = np.arcsin(np.clip(rays[..., 2], -1.0, 1.0))
    return yaw / PANO_STEP - 0.5, (PANO_TOP - pitch) / PANO_STEP - 0.5


@functools.lru_cache(maxsize=1)
def _march() -> tuple[np.ndarray, ...]:
    """Column-march constants: sample distances [S] and their field coords (x, y)
    [PANO_W, S]; each row's pitch and -tan(pitch) [PANO_H]; each column's yaw [PANO_W]."""
    distances, d = [], 0.5
    while d < FIELD * 0.75:  # past the field corner
        distances.append(d)
        d += max(0.5, 0.0075 * d)
    distances = np.array(distances)
    yaw = (np.arange(PANO_W) + 0.5) * PANO_STEP
    xs = _CAMERA[0] + np.cos(yaw)[:, None] * distances[None, :]
    ys = _CAMERA[1] + np.sin(yaw)[:, None] * distances[None, :]
    pitch = PANO_TOP - (np.arange(PANO_H) + 0.5) * PANO_STEP
    as_f32 = functools.partial(np.ascontiguousarray, dtype=np.float32)
    return as_f32(distances), as_f32(xs), as_f32(ys), pitch, as_f32(-np.tan(pitch)), yaw


def _shaded_lut() -> np.ndarray:
    """Packed RGB words [256 * SHADE_LEVELS]: palette entry i under shade level s at i * SHADE_LEVELS + s."""
    shade = np.linspace(SHADE_RANGE[0], SHADE_RANGE[1], SHADE_LEVELS)
    rgb = palette.LUT[:, None, :] * shade[None, :, None]
    water = np.arange(palette.LUT_SIZE) / (palette.LUT_SIZE - 1) < palette.WATER_LINE
    rgb[water] = palette.LUT[water][:, None, :]  # water stays flat
    return palette.pack_rgb(np.clip(np.round(rgb), 0, 255).astype(np.uint8)).ravel()


SHADED_LUT = _shaded_lut()


def _texture(height: np.ndarray) -> np.ndarray:
    """Packed RGB words [1024, 1024] of the palette with Lambert shading from the field's normals.

    Slopes are exaggerated `SHADE_RELIEF` times for the shading only: at 32 units over
    a 1024-unit field the true relief would shade almost flat. Flat ground gets shade 1.
    """
    world = height * np.float32(VERTICAL_SCALE * SHADE_RELIEF / 2)
    dz_dx = np.zeros_like(world)
    dz_dy = np.zeros_like(world)
    dz_dx[:, 1:-1] = world[:, 2:] - world[:, :-2]
    dz_dy[1:-1, :] = world[2:, :] - world[:-2, :]
    norm = dz_dx * dz_dx
    norm += dz_dy * dz_dy
    norm += 1.0
    np.sqrt(norm, out=norm)
    lambert = dz_dx
    lambert *= np.float32(-SUN[0])
    lambert -= np.float32(SUN[1]) * dz_dy
    lambert += np.float32(SUN[2])
    lambert /= norm
    lo, hi = SHADE_RANGE
    # shade = 0.3 + 0.7 * lambert / lambert(flat), as a level in 0..SHADE_LEVELS-1
    lambert *= np.float32(0.7 / SUN[2] * (SHADE_LEVELS - 1) / (hi - lo))
    lambert += np.float32((0.3 - lo) * (SHADE_LEVELS - 1) / (hi - lo) + 0.5)
    np.clip(lambert, 0, SHADE_LEVELS - 1, out=lambert)
    index = palette.lut_index(height)
    index *= SHADE_LEVELS
    index += lambert.astype(np.intp)
    return np.take(SHADED_LUT, index)


def _render_panorama(height: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray-march the terrain into an equirectangular (colour uint8, depth float32) panorama.

    For each yaw column the terrain's slope (h - z_cam) / d as seen from the camera is
    sampled outward; its running maximum is what the column shows. A panorama row of
    pitch φ hits the first sample whose running max reaches tan φ; the crossing is
    refined linearly between that sample and the one before. Beyond the field is sky.
    """
    distances, xs, ys, pitch, neg_tan, yaw = _march()
    n_samples = distances.size
    world = height * np.float32(VERTICAL_SCALE)
    # Off the field the ground is "infinitely" deep, so it never raises the horizon.
    ground = cv2.remap(world, xs, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=-1e7)
    slope = (ground - np.float32(CAMERA_HEIGHT)) / distances
    horizon = np.maximum.accumulate(slope, axis=1)

    # Sample k covers the rows r >= first[k] (those with tan(pitch_r) <= horizon[k]);
    # horizon only grows, so the hit sample of row r is the count of samples with first > r.
    first = np.searchsorted(neg_tan, -horizon.ravel()).reshape(PANO_W, n_samples)
    first += (np.arange(PANO_W) * (PANO_H + 1))[:, None]
    counts = np.bincount(first.ravel(), minlength=PANO_W * (PANO_H + 1)).reshape(PANO_W, PANO_H + 1)
    hit = np.cumsum(counts[:, ::-1], axis=1)[:, ::-1][:, 1:].T  # [PANO_H, PANO_W]
    hit = np.ascontiguousarray(hit, dtype=np.int32)
    sky = hit >= n_samples

    k = np.clip(hit, 1, n_samples - 1)
    at_k = k * PANO_W + np.arange(PANO_W, dtype=np.int32)  # flat index into ground.T [S, PANO_W]
    ground_t = np.ascontiguousarray(ground.T).ravel()
    d0, d1 = np.take(distances, k - 1), np.take(distances, k)
    tan_pitch = -neg_tan[:, None]
    gap0 = np.take(ground_t, at_k - PANO_W) - (CAMERA_HEIGHT + d0 * tan_pitch)  # < 0: ray above ground
    gap1 = np.take(ground_t, at_k) - (CAMERA_HEIGHT + d1 * tan_pitch)  # >= 0
    d_hit = d0 - (d1 - d0) * gap0 / np.maximum(gap1 - gap0, np.float32(1e-6))
    steep = hit == 0  # steeper than the first sample: the ground right under the camera
    d_hit = np.where(steep, (ground_t[None, :PANO_W] - np.float32(CAMERA_HEIGHT)) / tan_pitch, d_hit)
    d_hit[sky] = 0.0

    hit_x = (_CAMERA[0] + d_hit * np.cos(yaw).astype(np.float32)).astype(np.float32)
    hit_y = (_CAMERA[1] + d_hit * np.sin(yaw).astype(np.float32)).astype(np.float32)
    texture = _texture(height).view(np.uint8).reshape(FIELD, FIELD, 4)
    colour = cv2.remap(texture, hit_x, hit_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    depth = d_hit / np.cos(pitch).astype(np.float32)[:, None]
    depth[sky] = SKY_DEPTH
    haze = np.exp(depth * np.float32(-1.0 / HAZE_DISTANCE))  # 0 for sky
    colour = cv2.blendLinear(colour, _sky_image(), haze, 1.0 - haze)
    return np.ascontiguousarray(colour[..., :3]), depth


@functools.lru_cache(maxsize=1)
def _sky_image() -> np.ndarray:
    image = np.zeros((PANO_H, PANO_W, 4), np.uint8)  # RGBA, to blend with the packed texture
    image[..., :3] = SKY_RGB
    image.setflags(write=False)
    return image


def _cube_hits(rays: np.ndarray, depth: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Index of the cube each ray [N, 3] sees in front of the terrain `depth` [N], or -1.

    Only rays inside some cube's bounding cone reach the slab test.
    """
    offset = centres - _CAMERA
    dist = np.linalg.norm(offset, axis=1)
    cos_cone = np.cos(np.arcsin(np.minimum(1.0, CUBE_HALF_DIAGONAL / dist)))
    near = np.flatnonzero((rays @ (offset / dist[:, None]).T >= cos_cone - 1e-6).any(axis=1))
    found = np.full(len(rays), -1, dtype=np.int64)
    if near.size == 0:
        return found
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / rays[near][:, None, :]
        t_lo = (offset - CUBE_SIDE / 2)[None] * inv
        t_hi = (offset + CUBE_SIDE / 2)[None] * inv
    t_near = np.minimum(t_lo, t_hi).max(axis=2)
    t_far = np.maximum(t_lo, t_hi).min(axis=2)
    t = np.where((t_far >= t_near) & (t_near > 0), t_near, np.inf)  # [near, K]
    nearest = t.argmin(axis=1)
    visible = t[np.arange(near.size), nearest] < depth[near]
    found[near[visible]] = nearest[visible]
    return found


def _views_seeing(centres: np.ndarray, view_centres: np.ndarray) -> np.ndarray:
    """Flat indices of the views whose frustum may contain any cube (a conservative cone test)."""
    offset = centres - _CAMERA
    dist = np.linalg.norm(offset, axis=1)
    radius = np.arcsin(np.minimum(1.0, CUBE_HALF_DIAGONAL / dist))
    half_diagonal = math.atan(math.tan(math.radians(FOV_DEG) / 2) * math.sqrt(2))
    cos_angle = view_centres.reshape(-1, 3) @ (offset / dist[:, None]).T  # [views, K]
    angle = np.arccos(np.clip(cos_angle, -1.0, 1.0))
    return np.flatnonzero((angle <= half_diagonal + radius[None, :] + 0.02).any(axis=1))


def _nearest_cells(centres: np.ndarray, view_centres: np.ndarray) -> np.ndarray:
    """The (pitch, yaw) cell whose view-centre ray is closest in angle to each cube centre."""
    offset = centres - _CAMERA
    best = (view_centres.reshape(-1, 3) @ offset.T).argmax(axis=0)
    return np.stack(np.unravel_index(best, view_centres.shape[:2]), axis=1).astype(np.int64)


def _panorama_cubes(colour: np.ndarray, depth: np.ndarray, centres: np.ndarray) -> None:
    """Composite the cubes into the panorama in place, ray-testing only a window around each."""
    pitch = PANO_TOP - (np.arange(PANO_H) + 0.5) * PANO_STEP
    yaw = (np.arange(PANO_W) + 0.5) * PANO_STEP
    for centre in centres:
        offset = centre - _CAMERA
        dist = np.linalg.norm(offset)
        radius = math.asin(min(1.0, CUBE_HALF_DIAGONAL / dist)) + 2 * PANO_STEP
        c_pitch = math.asin(offset[2] / dist)
        c_yaw = math.atan2(offset[1], offset[0])
        rows = np.flatnonzero(np.abs(pitch - c_pitch) <= radius)
        lowest = min(math.pi / 2, abs(c_pitch) + radius)
        if math.cos(lowest) <= math.sin(radius):
            cols = np.arange(PANO_W)
        else:
            half = math.asin(math.sin(radius) / math.cos(lowest))
            cols = np.flatnonzero(np.abs(np.angle(np.exp(1j * (yaw - c_yaw)))) <= half)
        rays = _direction(pitch[rows][:, None], yaw[cols][None, :]).reshape(-1, 3)
        window = np.ix_(rows, cols)
        hits = _cube_hits(rays, depth[window].ravel().astype(np.float64), centres).reshape(len(rows), len(cols))
        patch = colour[window]
        patch[hits >= 0] = TARGET_RGB
        colour[window] = patch


def _place_targets(
    rng: np.random.Generator,
    height: np.ndarray,
    band_px: np.ndarray,
    view_rays: np.ndarray,
    view_depth: np.ndarray,
    view_centres: np.ndarray,
    reference_heights: bool = False,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Draw cube centres [3, 3] on the tree line, each visible in its cell; returns (centres, cells).

    A cube showing fewer than `MIN_VISIBLE_PX` of its own pixels in its cell's view
    (hidden by terrain or another cube, or too far away) is redrawn; after
    `MAX_REDRAWS` rounds the terrain is given up (None). This redraw rule is a
    departure from the reference code (docs/RULES.md §5.4).

    The cube stands on the ground at its own place, `height[y, x]`. With
    `reference_heights` it takes the height at the transposed place `height[x, y]`, as
    the reference code did (docs/RULES.md §5.3), so it floats or sinks off the tree line.
    """

    def draw_centre() -> np.ndarray:
        y, x = np.unravel_index(band_px[rng.integers(band_px.size)], height.shape)
        ground = height[x, y] if reference_heights else height[y, x]
        return np.array([x, y, ground * VERTICAL_SCALE + CUBE_LIFT], dtype=np.float64)

    n_yaws = view_centres.shape[1]
    centres = np.stack([draw_centre() for _ in range(NUM_TARGETS)])
    for _ in range(MAX_REDRAWS):
        cells = _nearest_cells(centres, view_centres)
        flat = cells[:, 0] * n_yaws + cells[:, 1]
        shown = [np.count_nonzero(_cube_hits(view_rays[v], view_depth[v], centres) == k) for k, v in enumerate(flat)]
        hidden = [k for k in range(NUM_TARGETS) if shown[k] < MIN_VISIBLE_PX]
        if not hidden:
            return centres, cells
        for k in hidden:
            centres[k] = draw_centre()
    return None


def _pad(panorama: np.ndarray) -> np.ndarray:
    return np.concatenate([panorama[:, -PANO_PAD:], panorama, panorama[:, :PANO_PAD]], axis=1)


def generate_camera(level: int, grid: tuple[int, int] = (10, 20), reference_heights: bool = False) -> Scene:
    """Generate the camera scene of `level`: the same bytes in every process.

    `views[i, j]` is the 64×64 view at pitch index i and yaw index j (see
    `view_angles`). Each of the 3 red cubes is placed uniformly on the tree line
    `0.5 <= h < 0.75`; its cell is the view whose centre ray is closest in angle to the
    cube centre, and a cube is redrawn until at least `MIN_VISIBLE_PX` of its own
    pixels show in that view (not hidden by terrain or another cube). If a terrain
    gives no such placement in `MAX_REDRAWS` draws, the terrain is redrawn. `image`
    is the panorama (yaw 0..360° across, pitch +22.5°..-90° down) with the cubes.

    `extras`: `height` (float32 [1024, 1024], world units), `targets_world` (float64
    [3, 3], cube centres x y z), `camera_pos` ([3]), `camera_height`, `fov_deg`,
    `cube_side`, `vertical_scale`, `sky_rgb`, `pitches` and `yaws` (radians),
    `pano_pitch_range` (radians, top and bottom of `image`) and `gamma`.

    `reference_heights` reproduces the reference code's transposed cube-height lookup,
    for comparisons only (docs/RULES.md §5.3): a level keeps its first terrain draw but
    gets other cubes, and so possibly another start (drawn after them).
    """
    grid = (int(grid[0]), int(grid[1]))
    rng = level_rng("camera", level, grid)
    rays, map_x, map_y, view_centres = _view_geometry(grid)
    n_views = grid[0] * grid[1]
    view_rays = rays.reshape(n_views, VIEW * VIEW, 3)

    for _ in range(MAX_TERRAINS):
        height, gamma, band_px = terrain_height(rng, (FIELD, FIELD), GAMMA_RANGE)
        pano, pano_depth = _render_panorama(height)
        mosaic = cv2.remap(_pad(pano), map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        mosaic_depth = cv2.remap(_pad(pano_depth), map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        views = mosaic.reshape(grid[0], VIEW, grid[1], VIEW, 3).transpose(0, 2, 1, 3, 4).reshape(n_views, VIEW * VIEW, 3)
        view_depth = mosaic_depth.reshape(grid[0], VIEW, grid[1], VIEW).transpose(0, 2, 1, 3).reshape(n_views, -1)
        placed = _place_targets(rng, height, band_px, view_rays, view_depth, view_centres, reference_heights)
        if placed is not None:
            break
    else:
        raise RuntimeError(f"level {level}: no visible target placement in {MAX_TERRAINS} terrains")
    centres, cells = placed

    for v in _views_seeing(centres, view_centres):
        hits = _cube_hits(view_rays[v], view_depth[v], centres)
        views[v, hits >= 0] = TARGET_RGB
    _panorama_cubes(pano, pano_depth, centres)

    pitches, yaws = view_angles(grid)
    start = draw_start(rng, grid)
    return Scene(
        level=int(level),
        views=views.reshape(grid[0], grid[1], VIEW, VIEW, 3),
        target_cells=cells,
        start=start,
        image=pano,
        extras={
            "height": height * np.float32(VERTICAL_SCALE),
            "targets_world": centres,
            "camera_pos": _CAMERA.copy(),
            "camera_height": CAMERA_HEIGHT,
            "fov_deg": FOV_DEG,
            "cube_side": CUBE_SIDE,
            "vertical_scale": VERTICAL_SCALE,
            "sky_rgb": SKY_RGB,
            "pitches": pitches,
            "yaws": yaws,
            "pano_pitch_range": (PANO_TOP, PANO_BOTTOM),
            "gamma": gamma,
        },
    )


def panorama_outline(scene: Scene, cell: tuple[int, int] | np.ndarray) -> np.ndarray:
    """A copy of `scene.image` (the panorama) with the view at `cell` = (pitch, yaw) outlined."""
    image = scene.image.copy()
    pitches, yaws = view_angles(scene.grid)
    pitch, yaw = float(pitches[int(cell[0])]), float(yaws[int(cell[1])])
    edge = np.linspace(-0.5, VIEW - 0.5, 4 * VIEW)
    first, last = np.full_like(edge, -0.5), np.full_like(edge, VIEW - 0.5)
    for rows, cols in ((first, edge), (edge, last), (last, edge[::-1]), (edge[::-1], first)):
        x, y = _pano_coords(_pixel_rays(pitch, yaw, rows, cols))
        points = np.stack([x, y], axis=1)
        breaks = np.flatnonzero(np.abs(np.diff(x)) > PANO_W / 2) + 1  # split where yaw wraps
        for piece in np.split(points, breaks):
            cv2.polylines(image, [np.round(piece).astype(np.int32)[:, None, :]], False, OUTLINE_RGB, 2)
    return image

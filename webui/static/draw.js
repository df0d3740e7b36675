// @ts-check
// The one drawing module for the pages' canvases: the palette and the marks (paths, start,
// found stars, target boxes, position box, grid lines) shared by the grid map (grid_map.js),
// the practice feedback (practice_feedback.js) and the replay (replay.js).
// The marks vsearch_core/viz.py also draws (draw_path) have its colours: tests/test_viz.py
// reads the four *_RGB constants below from this file and checks them against viz.py.

/** @typedef {number[]} RGB an [r, g, b] colour, 0–255 each */
/** @typedef {ArrayLike<number>} Cell a grid cell as (row, col) */
/** @typedef {{ w: number, h: number }} CellSize one cell's width and height in canvas pixels */
/** @typedef {string | ((step: number) => string)} PathColour one colour, or one per segment (by the step it ends at) */

// ---- the palette: one colour per meaning -------------------------------------------------

// every mark has a colour of its own, apart from the path's purple → yellow (as vsearch_core/viz.py)
export const START_RGB = [255, 255, 255]; // the start: a white dot with a dark outline
export const FOUND_RGB = [0, 220, 255]; // an INDICATE that found a target: a cyan star
export const TARGET_FOUND_RGB = [0, 200, 0]; // a found target's box: green
export const TARGET_MISSED_RGB = [255, 0, 0]; // a target not found (yet): red
export const OUTLINE_RGB = [0, 0, 0]; // the outline of the start, the stars and the position box on a scene
export const PATH_EARLY_RGB = [68, 1, 84]; // the path's first step (viz.py's _path_colour(0))
export const PATH_LATE_RGB = [253, 231, 37]; // its last (_path_colour(1))

// the grid map beside the view (the page's own colours, style.css)
export const MAP_BACKGROUND_RGB = [255, 255, 255];
export const MAP_LINE_RGB = [195, 201, 211]; // the cell lines
export const MAP_BORDER_RGB = [29, 35, 48]; // the outline of the whole grid (style.css --fg)
export const VISITED_RGB = [219, 228, 247]; // a visited cell's shade (the study's aid)
export const POSITION_RGB = [36, 86, 201]; // where the searcher is, on the map (style.css --accent)

// a scene or mosaic of views under the marks
export const POSITION_HALO_RGB = [255, 255, 255]; // the position box on a picture: white, outlined in OUTLINE_RGB
export const UNSEEN_RGB = [201, 206, 214]; // a cell whose view was never seen (the practice mosaic)
export const SCENE_LINE_RGB = [29, 35, 48]; // the cell lines over views, drawn faint (SCENE_LINE_ALPHA)
export const SCENE_LINE_ALPHA = 0.25;

/**
 * A CSS colour string from a palette entry.
 * @param {RGB} colour
 * @param {number} [alpha] opacity (0–1); omitted, the colour is opaque
 * @returns {string}
 */
export function rgb(colour, alpha) {
  const [r, g, b] = colour;
  return alpha === undefined ? `rgb(${r}, ${g}, ${b})` : `rgba(${r}, ${g}, ${b}, ${alpha})`;
}

/**
 * The path's colour at a fraction of the way through (0 = first step, 1 = last): early steps
 * dark purple, late steps yellow, so time reads off the colour. The same numbers as
 * vsearch_core/viz.py's `_path_colour` (which truncates, as Math.trunc).
 * @param {number} fraction
 * @returns {RGB}
 */
export function pathRGB(fraction) {
  const ramp = (k) => Math.trunc(PATH_EARLY_RGB[k] + fraction * (PATH_LATE_RGB[k] - PATH_EARLY_RGB[k]));
  return [ramp(0), ramp(1), ramp(2)];
}

/**
 * pathRGB as a CSS colour.
 * @param {number} fraction
 * @returns {string}
 */
export function pathColour(fraction) {
  return rgb(pathRGB(fraction));
}

/**
 * The time ramp for a path of `steps` steps: the colour of the segment that ends at step i.
 * @param {number} steps
 * @returns {(step: number) => string}
 */
export function timeRamp(steps) {
  const n = Math.max(steps, 1);
  return (i) => pathColour(i / n);
}

// ---- geometry ----------------------------------------------------------------------------

/**
 * "row,col", for sets of cells.
 * @param {Cell} cell
 * @returns {string}
 */
export function cellKey(cell) {
  return `${cell[0]},${cell[1]}`;
}

/**
 * The pixel at the middle of a (row, col) cell.
 * @param {Cell} cell
 * @param {CellSize} size
 * @returns {[number, number]}
 */
export function centre(cell, size) {
  return [(cell[1] + 0.5) * size.w, (cell[0] + 0.5) * size.h];
}

/**
 * The rectangle [x, y, width, height] of a box inside a cell: `inset` pixels in from its top
 * left, `trim` pixels narrower and lower than the cell (2 × inset unless given).
 * @param {Cell} cell
 * @param {CellSize} size
 * @param {number} inset
 * @param {number} [trim]
 * @returns {[number, number, number, number]}
 */
export function cellBox(cell, size, inset, trim = 2 * inset) {
  return [cell[1] * size.w + inset, cell[0] * size.h + inset, size.w - trim, size.h - trim];
}

/**
 * A move from a to b that wraps around the grid's columns (the camera's panorama): drawn,
 * it would cross the whole picture, so paths leave it out.
 * @param {Cell} a
 * @param {Cell} b
 */
export function wraps(a, b) {
  return Math.abs(a[1] - b[1]) > 1;
}

// ---- the marks ---------------------------------------------------------------------------

/**
 * The lines between the cells of a [rows, cols] grid, half a pixel in so 1 px lines are crisp.
 * `outer` draws the lines around the edge too (the map), otherwise only those inside (over views).
 * @param {CanvasRenderingContext2D} ctx
 * @param {ArrayLike<number>} grid [rows, cols]
 * @param {CellSize} size
 * @param {{ colour: string, lineWidth?: number, outer?: boolean }} style
 */
export function drawGridLines(ctx, grid, size, { colour, lineWidth = 1, outer = false }) {
  const [rows, cols] = [grid[0], grid[1]];
  const width = cols * size.w + 1;
  const height = rows * size.h + 1;
  const first = outer ? 0 : 1;
  const edge = outer ? 0 : 1; // how many lines short of the far edge they stop
  ctx.strokeStyle = colour;
  ctx.lineWidth = lineWidth;
  ctx.beginPath();
  for (let r = first; r <= rows - edge; r++) {
    ctx.moveTo(0, r * size.h + 0.5);
    ctx.lineTo(width, r * size.h + 0.5);
  }
  for (let c = first; c <= cols - edge; c++) {
    ctx.moveTo(c * size.w + 0.5, 0);
    ctx.lineTo(c * size.w + 0.5, height);
  }
  ctx.stroke();
}

/**
 * Fill cells (the visited shade).
 * @param {CanvasRenderingContext2D} ctx
 * @param {Iterable<Cell>} cells
 * @param {CellSize} size
 * @param {string} colour
 * @param {number} [offset] pixels right and down, to sit between the map's half-pixel lines
 */
export function fillCells(ctx, cells, size, colour, offset = 0) {
  ctx.fillStyle = colour;
  for (const cell of cells) ctx.fillRect(cell[1] * size.w + offset, cell[0] * size.h + offset, size.w, size.h);
}

/**
 * The path through the cell centres, positions[0] to positions[upto]. With one colour it is
 * one polyline; with a colour function each segment is stroked in colour(i), i the step it
 * ends at (moves that stay put are skipped). Wrap-around moves are never drawn.
 * @param {CanvasRenderingContext2D} ctx
 * @param {ArrayLike<Cell>} positions
 * @param {CellSize} size
 * @param {{ colour: PathColour, lineWidth: number, upto?: number }} style
 */
export function drawPath(ctx, positions, size, { colour, lineWidth, upto = positions.length - 1 }) {
  const last = Math.min(upto, positions.length - 1);
  if (last < 1) return;
  ctx.lineWidth = lineWidth;
  ctx.lineCap = "round";
  ctx.lineJoin = "round";
  if (typeof colour === "string") {
    ctx.strokeStyle = colour;
    ctx.beginPath();
    ctx.moveTo(...centre(positions[0], size));
    for (let i = 1; i <= last; i++) {
      const here = centre(positions[i], size);
      if (wraps(positions[i - 1], positions[i])) ctx.moveTo(...here);
      else ctx.lineTo(...here);
    }
    ctx.stroke();
    return;
  }
  for (let i = 1; i <= last; i++) {
    const a = positions[i - 1];
    const b = positions[i];
    if ((a[0] === b[0] && a[1] === b[1]) || wraps(a, b)) continue; // INDICATE, a bump into the edge, a wrap
    ctx.strokeStyle = colour(i);
    ctx.beginPath();
    ctx.moveTo(...centre(a, size));
    ctx.lineTo(...centre(b, size));
    ctx.stroke();
  }
}

/**
 * Where the path starts: a white dot with a dark outline (viz.py's radius, max(4, w / 8)).
 * @param {CanvasRenderingContext2D} ctx
 * @param {Cell} cell
 * @param {CellSize} size
 * @param {number} [radius]
 */
export function drawStart(ctx, cell, size, radius = Math.max(4, size.w / 8)) {
  ctx.fillStyle = rgb(START_RGB);
  ctx.strokeStyle = rgb(OUTLINE_RGB);
  ctx.lineWidth = 2;
  ctx.beginPath();
  ctx.arc(...centre(cell, size), radius, 0, 2 * Math.PI);
  ctx.fill();
  ctx.stroke();
}

/**
 * A five-pointed star centred on (x, y): an INDICATE that found a target.
 * @param {CanvasRenderingContext2D} ctx
 * @param {number} x
 * @param {number} y
 * @param {number} radius
 */
export function drawStar(ctx, x, y, radius) {
  ctx.fillStyle = rgb(FOUND_RGB);
  ctx.strokeStyle = rgb(OUTLINE_RGB);
  ctx.lineWidth = 1;
  ctx.beginPath();
  for (let i = 0; i < 10; i++) {
    const r = i % 2 ? radius * 0.45 : radius;
    const angle = -Math.PI / 2 + (i * Math.PI) / 5;
    ctx.lineTo(x + r * Math.cos(angle), y + r * Math.sin(angle));
  }
  ctx.closePath();
  ctx.fill();
  ctx.stroke();
}

/**
 * A found star in the middle of each cell where an INDICATE found a target.
 * @param {CanvasRenderingContext2D} ctx
 * @param {Iterable<Cell>} cells
 * @param {CellSize} size
 * @param {number} [radius]
 */
export function drawFoundStars(ctx, cells, size, radius = Math.max(6, size.w / 4)) {
  for (const cell of cells) drawStar(ctx, ...centre(cell, size), radius);
}

/**
 * A box around each target: green where a found cell is the target's cell, red otherwise
 * (targets that share a cell are found by one press, so share a colour).
 * @param {CanvasRenderingContext2D} ctx
 * @param {Iterable<Cell>} targets
 * @param {Iterable<Cell>} found the cells where an INDICATE found a target
 * @param {CellSize} size
 * @param {{ lineWidth: number, inset: number, trim?: number }} style see cellBox
 */
export function drawTargets(ctx, targets, found, size, { lineWidth, inset, trim }) {
  const foundKeys = new Set([...found].map(cellKey));
  ctx.lineWidth = lineWidth;
  for (const cell of targets) {
    ctx.strokeStyle = rgb(foundKeys.has(cellKey(cell)) ? TARGET_FOUND_RGB : TARGET_MISSED_RGB);
    ctx.strokeRect(...cellBox(cell, size, inset, trim));
  }
}

/**
 * The box around the searcher's cell. On the map it is one blue box; on a picture
 * (`onPicture`) a white box inside a thin dark one, which shows on any scene.
 * @param {CanvasRenderingContext2D} ctx
 * @param {Cell} cell
 * @param {CellSize} size
 * @param {{ onPicture?: boolean }} [style]
 */
export function drawPosition(ctx, cell, size, { onPicture = false } = {}) {
  if (!onPicture) {
    ctx.strokeStyle = rgb(POSITION_RGB);
    ctx.lineWidth = 3;
    ctx.strokeRect(...cellBox(cell, size, 2.5, 4));
    return;
  }
  ctx.lineWidth = 3;
  ctx.strokeStyle = rgb(POSITION_HALO_RGB);
  ctx.strokeRect(...cellBox(cell, size, 3));
  ctx.strokeStyle = rgb(OUTLINE_RGB);
  ctx.lineWidth = 1;
  ctx.strokeRect(...cellBox(cell, size, 1));
}

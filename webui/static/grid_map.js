// @ts-check
// The grid outline beside the view: where the searcher is, and (optionally) where it has been.

import {
  MAP_BACKGROUND_RGB, MAP_BORDER_RGB, MAP_LINE_RGB, VISITED_RGB,
  drawFoundStars, drawGridLines, drawPath, drawPosition, drawTargets, fillCells, rgb, timeRamp,
} from "/static/draw.js";

const CELL = 24;
/** @type {import("/static/draw.js").CellSize} */
const SIZE = { w: CELL, h: CELL };

export function makeGridCanvas(grid) {
  const [rows, cols] = grid;
  const canvas = document.createElement("canvas");
  canvas.width = cols * CELL + 1;
  canvas.height = rows * CELL + 1;
  canvas.className = "grid-map";
  canvas.dataset.testid = "grid-map";
  canvas.setAttribute("role", "img");
  return canvas;
}

/**
 * Draw the outline with the current cell filled.
 * options: visited (cells to shade, the study's aid), found (cells where a target was
 * indicated), targets (all target cells, only once the episode is over), path (a
 * polyline of cells, for feedback).
 */
export function drawGrid(canvas, grid, position, { visited = [], found = [], targets = [], path = [] } = {}) {
  const [rows, cols] = grid;
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  ctx.fillStyle = rgb(MAP_BACKGROUND_RGB);
  ctx.fillRect(0, 0, canvas.width, canvas.height);

  fillCells(ctx, visited, SIZE, rgb(VISITED_RGB), 0.5);
  drawGridLines(ctx, grid, SIZE, { colour: rgb(MAP_LINE_RGB), outer: true });
  ctx.strokeStyle = rgb(MAP_BORDER_RGB);
  ctx.lineWidth = 2;
  ctx.strokeRect(1, 1, cols * CELL - 1, rows * CELL - 1);

  canvas.dataset.pathLength = String(path.length); // what the map draws, for tests and tools
  // the path in the replay's and the scene's purple → yellow, early to late
  drawPath(ctx, path, SIZE, { colour: timeRamp(path.length - 1), lineWidth: 2 });
  drawTargets(ctx, targets, found, SIZE, { lineWidth: 2, inset: 4, trim: 7 });
  drawFoundStars(ctx, found, SIZE);
  if (position) drawPosition(ctx, position, SIZE);
  canvas.setAttribute("aria-label", position ? `position row ${position[0] + 1}, column ${position[1] + 1}` : "grid");
}

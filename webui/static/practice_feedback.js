// @ts-check
// Feedback after a practice search: the scene with the path and where the targets were.

import { loadImage } from "/static/common.js";
import {
  SCENE_LINE_ALPHA, SCENE_LINE_RGB, UNSEEN_RGB,
  drawFoundStars, drawGridLines, drawPath, drawStart, drawTargets, rgb, timeRamp,
} from "/static/draw.js";

const VIEW = 64;
/** @type {import("/static/draw.js").CellSize} */
const SIZE = { w: VIEW, h: VIEW };

/**
 * The full scene from the server when it offers one (`/api/session/episode/scene.png`,
 * only once the episode is over); otherwise a mosaic of the views the participant saw,
 * with the unseen cells grey, marked as the server marks its scene (vsearch_core/viz.py's
 * draw_path, through draw.js's palette): the path, its start, the found stars and the targets.
 */
export async function revealScene({ client, grid, seen, path, targets, found }) {
  try {
    const blob = await client.blob("/api/session/episode/scene.png");
    const img = await loadImage(URL.createObjectURL(blob));
    img.className = "view";
    img.dataset.testid = "practice-scene";
    img.alt = "the full scene with your path and the targets";
    return img;
  } catch {
    return mosaic({ grid, seen, path, targets, found });
  }
}

async function mosaic({ grid, seen, path, targets, found }) {
  const [rows, cols] = grid;
  const canvas = document.createElement("canvas");
  canvas.width = cols * VIEW;
  canvas.height = rows * VIEW;
  canvas.className = "view";
  canvas.dataset.testid = "practice-scene";
  canvas.setAttribute("role", "img");
  canvas.setAttribute("aria-label", "the views you saw, your path and the targets");
  const ctx = canvas.getContext("2d");
  ctx.fillStyle = rgb(UNSEEN_RGB);
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  const views = await Promise.all([...seen.entries()].map(async ([key, url]) => {
    try {
      return [key.split(",").map(Number), await loadImage(url)];
    } catch {
      return null;
    }
  }));
  for (const entry of views) {
    if (entry) ctx.drawImage(entry[1], entry[0][1] * VIEW, entry[0][0] * VIEW, VIEW, VIEW);
  }

  drawGridLines(ctx, grid, SIZE, { colour: rgb(SCENE_LINE_RGB, SCENE_LINE_ALPHA) });
  drawPath(ctx, path, SIZE, { colour: timeRamp(path.length - 1), lineWidth: 4 });
  if (path.length) drawStart(ctx, path[0], SIZE);
  drawFoundStars(ctx, found, SIZE);
  drawTargets(ctx, targets, found, SIZE, { lineWidth: 4, inset: 3 });
  return canvas;
}

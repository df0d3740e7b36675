// @ts-check
// Feedback after a practice search: the scene with the path and where the targets were.

import { loadImage } from "/static/common.js";

const VIEW = 64;

/**
 * The full scene from the server when it offers one (`/api/session/episode/scene.png`,
 * only once the episode is over); otherwise a mosaic of the views the participant saw,
 * with the unseen cells grey. Either way the path and the targets are marked.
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
  ctx.fillStyle = "#c9ced6";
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

  ctx.strokeStyle = "rgba(29, 35, 48, 0.25)";
  ctx.lineWidth = 1;
  ctx.beginPath();
  for (let r = 1; r < rows; r++) { ctx.moveTo(0, r * VIEW + 0.5); ctx.lineTo(canvas.width, r * VIEW + 0.5); }
  for (let c = 1; c < cols; c++) { ctx.moveTo(c * VIEW + 0.5, 0); ctx.lineTo(c * VIEW + 0.5, canvas.height); }
  ctx.stroke();

  /** @type {(cell: number[]) => [number, number]} the pixel at the middle of a (row, col) cell */
  const centre = (cell) => [(cell[1] + 0.5) * VIEW, (cell[0] + 0.5) * VIEW];
  ctx.strokeStyle = "rgba(36, 86, 201, 0.85)";
  ctx.lineWidth = 4;
  ctx.lineJoin = "round";
  ctx.beginPath();
  path.forEach((cell, i) => {
    const jump = i === 0 || Math.abs(path[i - 1][1] - cell[1]) > 1; // a wrap-around move
    if (jump) ctx.moveTo(...centre(cell));
    else ctx.lineTo(...centre(cell));
  });
  ctx.stroke();
  if (path.length) {
    ctx.fillStyle = "rgb(0, 200, 0)";
    ctx.beginPath();
    ctx.arc(...centre(path[0]), 7, 0, 2 * Math.PI);
    ctx.fill();
  }

  const foundKeys = new Set(found.map((cell) => `${cell[0]},${cell[1]}`));
  ctx.lineWidth = 4;
  for (const cell of targets) {
    ctx.strokeStyle = foundKeys.has(`${cell[0]},${cell[1]}`) ? "#1f8a4c" : "#d92d20";
    ctx.strokeRect(cell[1] * VIEW + 3, cell[0] * VIEW + 3, VIEW - 6, VIEW - 6);
  }
  return canvas;
}

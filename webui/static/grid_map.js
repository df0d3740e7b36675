// @ts-check
// The grid outline beside the view: where the searcher is, and (optionally) where it has been.

const CELL = 24;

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

function cellKey(cell) {
  return `${cell[0]},${cell[1]}`;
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
  ctx.fillStyle = "#ffffff";
  ctx.fillRect(0, 0, canvas.width, canvas.height);

  ctx.fillStyle = "#dbe4f7";
  for (const cell of visited) ctx.fillRect(cell[1] * CELL + 0.5, cell[0] * CELL + 0.5, CELL, CELL);

  ctx.strokeStyle = "#c3c9d3";
  ctx.lineWidth = 1;
  ctx.beginPath();
  for (let r = 0; r <= rows; r++) {
    ctx.moveTo(0.5, r * CELL + 0.5);
    ctx.lineTo(cols * CELL + 0.5, r * CELL + 0.5);
  }
  for (let c = 0; c <= cols; c++) {
    ctx.moveTo(c * CELL + 0.5, 0.5);
    ctx.lineTo(c * CELL + 0.5, rows * CELL + 0.5);
  }
  ctx.stroke();
  ctx.strokeStyle = "#1d2330";
  ctx.lineWidth = 2;
  ctx.strokeRect(1, 1, cols * CELL - 1, rows * CELL - 1);

  canvas.dataset.pathLength = String(path.length); // what the map draws, for tests and tools
  if (path.length > 1) {
    ctx.strokeStyle = "rgba(36, 86, 201, 0.7)";
    ctx.lineWidth = 2;
    ctx.beginPath();
    path.forEach((cell, i) => {
      const x = (cell[1] + 0.5) * CELL;
      const y = (cell[0] + 0.5) * CELL;
      const prev = path[i - 1];
      if (i === 0 || Math.abs(prev[1] - cell[1]) > 1) ctx.moveTo(x, y);
      else ctx.lineTo(x, y);
    });
    ctx.stroke();
  }

  const foundKeys = new Set(found.map(cellKey));
  ctx.lineWidth = 2;
  for (const cell of targets) {
    ctx.strokeStyle = foundKeys.has(cellKey(cell)) ? "#1f8a4c" : "#d92d20";
    ctx.strokeRect(cell[1] * CELL + 4, cell[0] * CELL + 4, CELL - 7, CELL - 7);
  }
  ctx.fillStyle = "#1f8a4c";
  for (const cell of found) {
    ctx.beginPath();
    ctx.arc((cell[1] + 0.5) * CELL, (cell[0] + 0.5) * CELL, CELL / 6, 0, 2 * Math.PI);
    ctx.fill();
  }

  if (position) {
    ctx.strokeStyle = "#2456c9";
    ctx.lineWidth = 3;
    ctx.strokeRect(position[1] * CELL + 2.5, position[0] * CELL + 2.5, CELL - 4, CELL - 4);
  }
  canvas.setAttribute("aria-label", position ? `position row ${position[0] + 1}, column ${position[1] + 1}` : "grid");
}

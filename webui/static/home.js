// @ts-check
// Home page: a fresh guest id for the demo link, and a random agent replay behind the replay tile.

import { api } from "/static/common.js";

const guest = `guest-${Math.random().toString(36).slice(2, 10)}`;
const demoLink = /** @type {HTMLAnchorElement} */ (document.getElementById("demo-link"));
demoLink.href = `/play/demo?pid=${guest}`;

async function pickReplay() {
  const tile = /** @type {HTMLAnchorElement} */ (document.getElementById("replay-link"));
  try {
    const answer = await api("/api/replays/random?player=agent");
    if (answer && answer.id) tile.href = `/replays/${encodeURIComponent(answer.id)}`;
  } catch {
    tile.removeAttribute("href");
    document.getElementById("replay-note").textContent =
      "No agent replays recorded yet: start an evaluation (POST /api/evaluations) or an agent episode (POST /api/episodes) on this server to make some.";
  }
}

pickReplay();

// @ts-check
// The results page: Table 4.1 of the thesis rebuilt from our rows, the thesis's numbers beside them.
// Each of our cells shows mean±std over runs, [the standard error over levels] where it was measured,
// and a mark against the thesis (docs/RULES.md §4.3): ✓ within tolerance, ≈ outside it by no more than
// the combined uncertainty, ✗ outside by more.

import { api, h, clear, formatMetric } from "/static/common.js";

const ENV_ORDER = ["gaussian", "terrain", "camera"];
const AGENT_ORDER = ["random", "greedy", "exhaustive", "handcrafted", "human", "temporal", "spatial"];
/** @type {Array<[key: string, label: string, digits: number]>} */
const METRICS = [["spl", "SPL", 2], ["success", "success", 2], ["length", "length", 2]];
const MARKS = { within: "✓", uncertain: "≈", outside: "✗" };
const VERDICT_TEXT = {
  within: "within the fidelity tolerance",
  uncertain: "outside the tolerance by no more than the combined uncertainty",
  outside: "outside the tolerance by more than the combined uncertainty",
};

/** One of our cells: mean±std over runs, the standard error over levels, and the verdict mark. */
function oursCell(stat, digits, verdict) {
  /** @type {Array<string | Node>} */
  const parts = [formatMetric(stat, digits)];
  if (stat && typeof stat.se === "number") parts.push(h("span", { class: "se", title: `standard error over ${stat.n_levels ?? "?"} levels` }, ` [${stat.se.toFixed(digits)}]`));
  if (verdict) parts.push(h("span", { class: `verdict ${verdict}`, title: VERDICT_TEXT[verdict] }, ` ${MARKS[verdict]}`));
  return parts;
}

/** Which thesis row a row of ours answers: the server says (`thesis_agent`); thesis rows are their own. */
function thesisAgent(row) {
  return row.missing ? row.agent : row.thesis_agent ?? null;
}

function rank(list, value) {
  const i = list.indexOf(value);
  return i < 0 ? list.length : i;
}

function sortRows(rows) {
  return rows.slice().sort((a, b) =>
    rank(ENV_ORDER, a.env) - rank(ENV_ORDER, b.env) || String(a.env).localeCompare(String(b.env)) ||
    rank(AGENT_ORDER, thesisAgent(a) ?? a.agent) - rank(AGENT_ORDER, thesisAgent(b) ?? b.agent) ||
    String(a.agent).localeCompare(String(b.agent)));
}

function runsText(row) {
  if (row.runs === undefined && row.episodes === undefined) return "–";
  const unit = row.kind === "human" ? "participant" : "run";
  const runs = row.runs ?? "?";
  return `${runs} ${unit}${runs === 1 ? "" : "s"} × ${row.episodes ?? "?"}`;
}

/** A short label for where a row came from; the whole source is its hover text. */
function sourceCell(source) {
  if (!source) return "";
  const text = String(source);
  const evaluation = /^evaluation (\S+)( on study .*)?$/.exec(text);
  if (evaluation) return h("a", { href: `/api/evaluations/${encodeURIComponent(evaluation[1])}`, title: text }, "evaluation");
  if (text.startsWith("/") || text.startsWith("http")) return h("a", { href: text, title: text }, "link");
  const label = text.startsWith("vsearch reproduce") ? "shipped table" : text.startsWith("study ") ? text : text.split(" (")[0];
  return h("span", { title: text }, label);
}

/** Links to watch a row's agent on the first test level, and beside another agent there (played on demand). */
function watchLinks(row) {
  if (row.kind === "human" || !["gaussian", "terrain", "camera"].includes(row.env)) return null;
  const base = `/api/replays/watch?env=${encodeURIComponent(row.env)}&agent=${encodeURIComponent(row.agent)}`;
  const other = row.agent === "exhaustive" ? "greedy" : "exhaustive";
  return h("span", { class: "watch" }, " · ",
    h("a", { href: base, testid: "watch-replay", title: `a replay of ${row.agent} on the first test level` }, "watch"), " · ",
    h("a", { href: `${base}&versus=${other}`, testid: "watch-compare", title: `${row.agent} beside ${other} on the same level` }, `vs ${other}`));
}

function buildTable(rows, thesis) {
  const thesisFor = (row) => thesis.find((t) => t.env === row.env && t.agent === row.thesis_agent) || null;
  // every thesis row appears: ours beside it when we have one, dashes when we do not yet
  const ours = sortRows(rows);
  const covered = new Set(ours.map(thesisFor).filter(Boolean));
  const missing = thesis.filter((t) => !covered.has(t)).map((t) => ({ ...t, missing: true }));
  const all = sortRows([...ours, ...missing]);

  const head = h("thead", {},
    h("tr", {}, h("th", { rowspan: 2 }, "env"), h("th", { rowspan: 2 }, "agent"),
      METRICS.map(([, label]) => h("th", { colspan: 2 }, label)),
      h("th", { rowspan: 2, title: "the row's worst cell" }, "vs thesis"),
      h("th", { rowspan: 2 }, "runs × levels"), h("th", { rowspan: 2, style: "text-align:left" }, "source")),
    h("tr", {}, METRICS.map(() => [h("th", {}, "ours"), h("th", {}, "thesis")])));
  const body = h("tbody", {});
  let previousEnv = null;
  for (const row of all) {
    const t = row.missing ? row : thesisFor(row);
    const tr = h("tr", { class: row.env !== previousEnv ? "env-start" : "", dataset: { env: row.env, agent: row.agent, kind: row.kind || "" } },
      h("td", {}, row.env),
      h("td", {}, row.agent, row.kind ? h("span", { class: "kind" }, row.kind) : null),
      METRICS.map(([key, , digits]) => [
        h("td", { class: "ours", dataset: { metric: key, verdict: (row.verdicts || {})[key] || "" } },
          row.missing ? "–" : oursCell(row[key], digits, (row.verdicts || {})[key])),
        h("td", { class: "thesis" }, t ? formatMetric(t[key], digits) : ""),
      ]),
      h("td", { class: "verdict-cell", testid: "row-verdict" },
        row.verdict ? h("span", { class: `verdict ${row.verdict}`, title: VERDICT_TEXT[row.verdict] }, MARKS[row.verdict]) : ""),
      h("td", {}, row.missing ? "" : runsText(row)),
      h("td", { class: "source" }, row.missing ? "not run yet" : [sourceCell(row.source), watchLinks(row),
        row.note ? h("details", { class: "note" }, h("summary", {}, "note"), row.note) : null]));
    previousEnv = row.env;
    body.append(tr);
  }
  return h("table", { class: "results", testid: "results-table" }, head, body);
}

/** Evaluations queued without the admin token: their own list, never a row of the table above. */
function buildAnonymous(rows) {
  const head = h("thead", {}, h("tr", {}, ...["env", "agent", "SPL", "success", "length", "runs × levels", "protocol", "evaluation"]
    .map((t) => h("th", {}, t))));
  const body = h("tbody");
  for (const row of rows) {
    body.append(h("tr", { dataset: { env: row.env, agent: row.agent } },
      h("td", {}, row.env), h("td", {}, row.agent),
      METRICS.map(([key, , digits]) => h("td", { dataset: { metric: key } }, formatMetric(row[key], digits))),
      h("td", {}, runsText(row)),
      h("td", { title: "every test level × 3 sampled runs" }, row.full_protocol ? "full" : "partial"),
      h("td", { class: "source" }, h("a", { href: `/api/evaluations/${encodeURIComponent(row.id)}` }, row.id))));
  }
  return h("section", { testid: "anonymous-evaluations" },
    h("h2", {}, "Anonymous evaluations"),
    h("p", { class: "muted" }, "Queued by anyone through POST /api/evaluations, without the admin token. They are listed ",
      "here as they came and never change the table above, whose rows come from the full protocol (the 100 test ",
      "levels × 3 runs) or from runs the admin started."),
    rows.length ? h("table", { class: "results", testid: "anonymous-table" }, head, body)
      : h("p", { class: "muted" }, "None yet."));
}

/** A paired difference with its 95 % interval and verdict: "+1.2 [−3.0, +5.1] tie". */
function pairedText(cell, digits) {
  const sign = (v) => (v >= 0 ? "+" : "") + v.toFixed(digits);
  return `${sign(cell.difference)} [${sign(cell.ci95[0])}, ${sign(cell.ci95[1])}] ${cell.verdict}`;
}

/** The shipped agents against their bars, paired level by level, on the test and the fresh block. */
function buildBars(rows) {
  const head = h("thead", {}, h("tr", {}, ...["env", "agent", "bar", "levels", "seeds", "length (agent, bar)",
    "Δ length [95 % CI]", "Δ SPL [95 % CI]", "Δ success [95 % CI]"].map((t) => h("th", {}, t))));
  const body = h("tbody");
  for (const row of rows) {
    const m = row.metrics;
    body.append(h("tr", { dataset: { env: row.env, agent: row.agent, block: row.block } },
      h("td", {}, row.env), h("td", {}, row.agent), h("td", {}, row.bar),
      h("td", {}, `${row.block}: ${row.levels} × ${row.runs} runs`), h("td", {}, String(row.seeds)),
      h("td", {}, `${m.length.a.toFixed(1)}, ${m.length.b.toFixed(1)}`),
      h("td", { class: `verdict-${m.length.verdict}` }, pairedText(m.length, 1)),
      h("td", {}, pairedText(m.spl, 3)), h("td", {}, pairedText(m.success, 3))));
  }
  return h("section", { testid: "bar-verdicts" },
    h("h2", {}, "The agents against their bars"),
    h("p", { class: "muted" }, "Each shipped policy against the baseline that sets its bar, on the same levels: the ",
      "difference agent − bar of the per-level means with its 95 % interval from a paired bootstrap (docs/RULES.md §4.5). ",
      "Better or worse only when the whole interval lies on one side of 0; otherwise a tie. Length counts every ",
      "episode here, a failure at its steps."),
    rows.length ? h("table", { class: "results", testid: "bars-table" }, head, body)
      : h("p", { class: "muted" }, "Not measured in this install."));
}

function statText(stat, digits) {
  return stat && stat.mean != null ? `${stat.mean.toFixed(digits)}±${(stat.std || 0).toFixed(digits)}` : "n/a";
}

/** The shipped agents: how long they trained, how they play (sampled and argmax), their curves. */
function buildPolicies(rows) {
  if (!rows.length) return h("p", { class: "muted" }, "No shipped policies in this install.");
  const head = h("thead", {}, h("tr", {}, ...["policy", "env steps", "wall h", "SPL", "success", "length",
    "argmax length (success)", "thesis length − 1"].map((t) => h("th", {}, t))));
  const body = h("tbody");
  for (const p of rows) {
    const argmax = p.argmax ? `${statText(p.argmax.length, 1)} (${statText(p.argmax.success, 2)})` : "n/a";
    body.append(h("tr", { title: p.chosen_on || "" },
      h("td", {}, p.name), h("td", {}, p.env_steps.toLocaleString("en")),
      h("td", {}, p.wall_hours == null ? "n/a" : p.wall_hours.toFixed(1)),
      h("td", {}, statText(p.sampled.spl, 2)), h("td", {}, statText(p.sampled.success, 2)),
      h("td", {}, statText(p.sampled.length, 1)), h("td", {}, argmax), h("td", {}, p.thesis_length)));
  }
  const figures = rows.filter((p) => p.curve).map((p) =>
    h("figure", {}, h("img", { src: p.curve, alt: `training curves of ${p.name}`, loading: "lazy" }),
      h("figcaption", { class: "muted" }, p.name)));
  for (const p of rows.filter((row) => row.lengths)) {
    figures.push(h("figure", {}, h("img", { src: p.lengths, alt: `episode lengths of ${p.name}`, loading: "lazy" }),
      h("figcaption", { class: "muted" }, `${p.name}: episode lengths beside the baselines' (validation levels)`)));
  }
  return h("div", {}, h("table", { class: "results", testid: "policies-table" }, head, body),
    h("div", { class: "curves" }, ...figures));
}

/** The thesis's Appendix B and C figures, as `vsearch reproduce figures` drew them. */
function buildAppendix(figures) {
  if (!figures.length) return h("div");
  return h("section", { testid: "appendix" }, h("h3", {}, "Appendix figures"),
    h("div", { class: "curves" }, ...figures.map((f) =>
      h("figure", {}, h("a", { href: f.url, title: "full size" }, h("img", { src: f.url, alt: f.caption, loading: "lazy" })),
        h("figcaption", { class: "muted" }, f.caption)))));
}

/** The thesis's Figs 4.1 and 4.2 from the committed sweeps; each caption carries its budget. */
function buildSweepFigures(figures) {
  const section = h("section", { testid: "sweep-figures" }, h("h3", {}, "Figures 4.1 and 4.2"));
  if (!figures.length) {
    section.append(h("p", { class: "muted" }, "Not drawn yet: ", h("code", {}, "vsearch experiment plot SWEEP_DIR..."),
      " draws them from the trials of ", h("code", {}, "vsearch experiment scaling"), " and ",
      h("code", {}, "generalization"), "."));
    return section;
  }
  section.append(h("div", { class: "curves" }, ...figures.map((f) =>
    h("figure", {}, h("a", { href: f.url, title: "full size" }, h("img", { src: f.url, alt: f.caption, loading: "lazy" })),
      h("figcaption", { class: "muted" }, f.caption)))));
  return section;
}

async function showPolicies() {
  const box = document.getElementById("policies");
  try {
    clear(box).append(buildPolicies(await api("/api/results/policies")));
  } catch (err) {
    clear(box).append(h("p", { class: "error" }, `Cannot load the policies: ${err.message}`));
  }
}

async function main() {
  showPolicies();
  const results = document.getElementById("results");
  const curves = document.getElementById("curves");
  let data;
  try {
    data = await api("/api/results");
  } catch (err) {
    clear(results).append(h("p", { class: "error" }, `Cannot load the results: ${err.message}`));
    clear(curves);
    return;
  }
  clear(results).append(buildTable(data.rows || [], data.thesis || []),
    h("p", { class: "muted" }, "Run more with ", h("code", {}, "vsearch evaluate --env ENV --agent AGENT"),
      " or POST /api/evaluations; the admin's finished evaluations appear in the table, anyone else's below it."),
    buildBars(data.bars || []),
    buildAnonymous(data.anonymous || []),
    buildSweepFigures(data.figures || []),
    buildAppendix(data.appendix || []));
  clear(curves);
  if (!data.curves || !data.curves.length) {
    curves.append(h("p", { class: "muted" }, "No learning curves yet: figures under the server's runs folder ",
      "($VSEARCH_RUNS_DIR, default runs/) appear here, e.g. from ",
      h("code", {}, "vsearch plot curves runs/RUN --out runs/curves.png"), "."));
  }
  for (const src of data.curves || []) {
    const name = decodeURIComponent(src.split("/").pop().replace(/\.png$/, ""));
    curves.append(h("figure", {}, h("img", { src, alt: `learning curve ${name}`, loading: "lazy" }), h("figcaption", { class: "muted" }, name)));
  }
}

main();

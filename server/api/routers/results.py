"""The Table-4.1-style results: finished evaluations, human rows from studies, the thesis's numbers.

Each row of ours carries, beside mean ± std over runs, its standard error over levels
where it was measured (`vsearch reproduce table`) and a verdict per metric against the
thesis (docs/RULES.md §4.3), the same as the CLI's table.
"""

from __future__ import annotations

import json
import re
from datetime import datetime
from pathlib import Path
from typing import Literal

from fastapi import APIRouter, HTTPException, Response
from fastapi.responses import FileResponse
from pydantic import BaseModel
from sqlalchemy import select

from server.api.deps import SessionDep, SettingsDep
from server.core import models
from server.schemas import ResultRow, Results, Stat
from server.services.study_store import human_row
from vsearch_core import thesis
from vsearch_core.baselines import BASELINES
from vsearch_core.envs.specs import DEFAULT_GRIDS, NUM_TEST_LEVELS, NUM_TEST_RUNS
from vsearch_core.experiments import table as table_rules
from vsearch_core.experiments.sweep_figures import FIGURES as SWEEP_FIGURES
from vsearch_core.experiments.sweep_figures import caption as figure_caption
from vsearch_core.experiments.verdicts import load_bar_verdicts

Verdict = Literal["within", "uncertain", "outside"]


class LevelStat(Stat):
    """mean ± std over runs, and the standard error over levels when it was measured."""

    se: float | None = None
    sd_levels: float | None = None
    n_levels: int | None = None


class JudgedRow(ResultRow):
    spl: LevelStat
    success: LevelStat
    length: LevelStat
    verdicts: dict[str, Verdict | None] = {}
    """Per metric: within the fidelity tolerance, outside it by at most the combined uncertainty, or outside."""
    verdict: Verdict | None = None
    """The row's worst cell; null where the thesis has no such row."""
    note: str = ""
    thesis_agent: str | None = None
    """The agent of the thesis row this row was judged against (null: none), so the page needs no guess."""


class AnonymousRow(ResultRow):
    """An evaluation anyone queued without the admin token: listed apart, never a row of the table."""

    id: str
    full_protocol: bool
    """Whether it covered the protocol (every test level × at least NUM_TEST_RUNS sampled runs)."""
    finished_at: datetime | None = None


class BarCell(BaseModel):
    a: float
    """the agent's mean over the levels"""
    b: float
    """the bar baseline's mean over the same levels"""
    difference: float
    ci95: list[float]
    """95 % interval of the paired difference (bootstrap over levels, and seeds where there are several)"""
    verdict: Literal["better", "tie", "worse"]


class BarVerdict(BaseModel):
    """A shipped policy against the baseline that sets its bar, paired on one block of levels (docs/RULES.md §4.5)."""

    env: str
    agent: str
    bar: str
    block: Literal["test", "fresh"]
    levels: str
    runs: int
    seeds: int
    metrics: dict[str, BarCell]
    """length (every episode, a failure at its steps), spl and success"""


class AppendixFigure(BaseModel):
    url: str
    caption: str


class JudgedResults(Results):
    rows: list[JudgedRow]
    anonymous: list[AnonymousRow] = []
    """Anonymous evaluations on the test levels, newest first: their own list, never in `rows`."""
    bars: list[BarVerdict] = []
    """The shipped agents against their bars on the test and the fresh block, with paired 95 % intervals."""
    appendix: list[AppendixFigure] = []
    """The thesis's Appendix B and C figures as `vsearch reproduce figures` drew them (committed PNGs)."""
    figures: list[AppendixFigure] = []
    """The thesis's Figs 4.1 and 4.2 as `vsearch experiment plot` drew them from the committed sweeps,
    each caption with its budget beside the thesis's; empty until a sweep is plotted."""

router = APIRouter(prefix="/results", tags=["results"])
CURVE_NAME = re.compile(r"^[A-Za-z0-9_.-]{1,200}$")

def kind_of(agent: str) -> str:
    return "human" if agent == "human" else "baseline" if agent in BASELINES else "agent"


def _row(metrics: dict, *, source: str, runs: int, episodes: int) -> ResultRow:
    agent = metrics["agent"]
    return ResultRow(env=metrics["env"], agent=agent, kind=kind_of(agent), spl=Stat(**metrics["spl"]),
                     success=Stat(**metrics["success"]), length=Stat(**metrics["length"]), runs=runs,
                     episodes=episodes, source=source)


def judged_row(env: str, agent: str, kind: str, metrics: dict, *, source: str, runs: int | None,
               episodes: int | None, note: str | None = None) -> JudgedRow:
    """A row of ours with each metric judged against the thesis row it answers (docs/RULES.md §4.3).

    `env` may carry a grid label (gaussian-15x15); only default-grid rows have a thesis row.
    """
    compared = table_rules.compare({**metrics, "kind": kind}, env, agent)
    stats = {m: LevelStat(**{k: v for k, v in (metrics.get(m) or {"mean": None, "std": None}).items()
                             if k in LevelStat.model_fields}) for m in table_rules.METRICS}
    matched = "human" if kind == "human" else agent
    return JudgedRow(env=env, agent=agent, kind=kind, runs=runs, episodes=episodes, source=source, **stats,
                     verdicts={m: compared[m]["verdict"] for m in table_rules.METRICS},
                     verdict=compared["verdict"], note=compared["note"] if note is None else note,
                     thesis_agent=matched if thesis.thesis_row(env, matched) else None)


def thesis_rows() -> list[ResultRow]:
    return [_row(r, source="thesis Table 4.1", runs=NUM_TEST_RUNS, episodes=NUM_TEST_LEVELS) for r in thesis.thesis_rows()]


def shipped_rows() -> list[JudgedRow]:
    """Rows measured by `vsearch reproduce table` and shipped in the package, so a fresh install has them."""
    table = thesis.shipped_table()
    if table is None:
        return []
    source = f"vsearch reproduce table ({table.get('measured', 'shipped')})"
    levels = table.get("levels", table.get("episodes"))
    return [
        judged_row(r["env"], r["agent"], kind_of(r["agent"]), {m: r[m]["ours"] for m in table_rules.METRICS},
                   source=source, runs=table["runs"], episodes=levels, note=r.get("note"))
        for r in table["rows"] if r.get("kind") != "human"
    ]


def env_label(env: str, grid: tuple[int, int]) -> str:
    return env if tuple(grid) == DEFAULT_GRIDS[env] else f"{env}-{grid[0]}x{grid[1]}"


def curve_files(runs_dir: Path) -> dict[str, Path]:
    """Learning-curve PNGs under the training-logs folder, by a flat URL-safe name."""
    if not runs_dir.is_dir():
        return {}
    out = {}
    for path in sorted(runs_dir.rglob("*.png"))[:200]:
        name = "__".join(path.relative_to(runs_dir).with_suffix("").parts)
        if CURVE_NAME.fullmatch(name):
            out[name] = path
    return out


ANONYMOUS_LISTED = 50


def full_protocol(e: models.Evaluation) -> bool:
    """Every test level, at least the protocol's runs, sampled play: the shape of a Table 4.1 row."""
    return e.episodes >= NUM_TEST_LEVELS and e.runs >= NUM_TEST_RUNS and not e.deterministic


def by_admin(e: models.Evaluation) -> bool:
    return e.client == "admin"


@router.get("", response_model=JudgedResults)
def results(session: SessionDep, settings: SettingsDep) -> JudgedResults:
    """Table 4.1: the shipped protocol rows, rows the admin measured, and humans per study, beside the thesis's.

    Only an evaluation the admin queued becomes a row, and it replaces a shipped row only when it
    covers as much (the full protocol). Anonymous evaluations are listed apart, in `anonymous`.
    """
    shipped = {(r.env, r.agent): r for r in shipped_rows()}
    best: dict[tuple[str, str], models.Evaluation] = {}
    anonymous: list[AnonymousRow] = []
    # evaluations on a study's private levels are not on the test set: they appear beside that study's humans
    for e in session.scalars(select(models.Evaluation).where(models.Evaluation.status == "done",
                                                             models.Evaluation.study_id.is_(None))
                             .order_by(models.Evaluation.finished_at)):
        key = (env_label(e.env, (e.grid_h, e.grid_w)), e.agent)
        if not by_admin(e):
            anonymous.append(_anonymous_row(key[0], e))
            continue
        old = best.get(key)
        if old is None or (full_protocol(e), e.episodes * e.runs) >= (full_protocol(old), old.episodes * old.runs):
            best[key] = e
    for key, e in list(best.items()):
        row = shipped.get(key)  # the shipped row is the full protocol: only a run as full replaces it
        if row is not None and not full_protocol(e):
            del best[key]
    rows = [r for key, r in shipped.items() if key not in best]
    for (env, agent), e in sorted(best.items()):
        m = e.metrics or {}
        rows.append(judged_row(env, agent, kind_of(agent), m, runs=e.runs, episodes=e.episodes,
                               source=f"evaluation {e.id}"))
    for study in session.scalars(select(models.Study).order_by(models.Study.slug)):
        row = human_row(session, study)
        env = env_label(study.protocol["env"], tuple(study.protocol["grid"]))
        if row is not None:
            rows.append(judged_row(env, "human", "human", row,
                                   runs=row["runs"], episodes=row["episodes"], source=f"study {study.slug}"))
        if study.published:  # agents on the study's own levels, beside its humans (admin-only until published)
            for e in session.scalars(select(models.Evaluation).where(models.Evaluation.study_id == study.id,
                                                                     models.Evaluation.status == "done")
                                     .order_by(models.Evaluation.finished_at)):
                rows.append(judged_row(env, e.agent, kind_of(e.agent), e.metrics or {}, runs=e.runs,
                                       episodes=e.episodes, source=f"evaluation {e.id} on study {study.slug}'s levels"))
    curves = [f"/api/results/curves/{name}.png" for name in curve_files(settings.runs_dir)]
    anonymous.reverse()
    bars = [BarVerdict(**e) for e in load_bar_verdicts() if e["block"] in ("test", "fresh")]
    appendix = [AppendixFigure(url=f"/api/results/appendix/{name}.png", caption=caption)
                for name, caption in APPENDIX_FIGURES.items() if (APPENDIX_DIR / f"{name}.png").is_file()]
    return JudgedResults(rows=rows, thesis=thesis_rows(), curves=curves, anonymous=anonymous[:ANONYMOUS_LISTED], bars=bars,
                         appendix=appendix, figures=sweep_figures())


APPENDIX_DIR = Path(table_rules.__file__).parent / "results"
APPENDIX_FIGURES = {  # the only files the appendix route serves, by name
    "appendix-b-search-paths": "Appendix B: every baseline and both shipped agents on gaussian level 1000000000 (docs/RULES.md §4.6)",
    "appendix-c-memory": "Appendix C: the shipped spatial agent's memory, first three PCA components as RGB, "
                         "over an episode, beside an untrained spatial network's",
}


@router.get("/appendix/{name}.png", response_class=Response,
            responses={200: {"content": {"image/png": {}}, "description": "a PNG image"}})
def appendix_figure(name: str):
    """One of the thesis's appendix figures shipped under vsearch_core/experiments/results/."""
    path = APPENDIX_DIR / f"{name}.png"
    if name not in APPENDIX_FIGURES or not path.is_file():
        raise HTTPException(404, f"no appendix figure {name!r}; there are: {', '.join(APPENDIX_FIGURES)}")
    return FileResponse(path, media_type="image/png")


def sweep_figures() -> list[AppendixFigure]:
    """Figs 4.1 and 4.2 where they are committed (PNG and JSON), captioned from their JSON."""
    listed = []
    for name in SWEEP_FIGURES:
        png, meta = APPENDIX_DIR / f"{name}.png", APPENDIX_DIR / f"{name}.json"
        if png.is_file() and meta.is_file():
            listed.append(AppendixFigure(url=f"/api/results/figures/{name}.png", caption=figure_caption(json.loads(meta.read_text()))))
    return listed


@router.get("/figures/{name}.png", response_class=Response,
            responses={200: {"content": {"image/png": {}}, "description": "a PNG image"}})
def sweep_figure(name: str):
    """Fig. 4.1 or 4.2 as committed under vsearch_core/experiments/results/ by `vsearch experiment plot`."""
    path = APPENDIX_DIR / f"{name}.png"
    if name not in SWEEP_FIGURES or not path.is_file():
        drawn = [n for n in SWEEP_FIGURES if (APPENDIX_DIR / f"{n}.png").is_file()]
        raise HTTPException(404, f"no figure {name!r}; drawn so far: {', '.join(drawn) or 'none'} "
                                 "(`vsearch experiment plot` draws them from the sweeps)")
    return FileResponse(path, media_type="image/png")


def _anonymous_row(env: str, e: models.Evaluation) -> AnonymousRow:
    m = e.metrics or {}
    stat = lambda k: Stat(**{f: (m.get(k) or {}).get(f) for f in ("mean", "std")})  # noqa: E731
    return AnonymousRow(env=env, agent=e.agent, kind=kind_of(e.agent), spl=stat("spl"), success=stat("success"),
                        length=stat("length"), runs=e.runs, episodes=e.episodes, source=f"anonymous evaluation {e.id}",
                        id=e.id, full_protocol=full_protocol(e), finished_at=e.finished_at)


@router.get("/curves/{name}.png", response_class=Response,
            responses={200: {"content": {"image/png": {}}, "description": "a PNG image"}})
def curve(name: str, settings: SettingsDep):
    """A learning-curve PNG listed by GET /api/results."""
    path = curve_files(settings.runs_dir).get(name) if CURVE_NAME.fullmatch(name) else None
    if path is None:
        raise HTTPException(404, "no such learning curve")
    return FileResponse(path, media_type="image/png")


# ---- the shipped policies: how they were trained and how they play --------------------------
class PolicyRow(BaseModel):
    """One shipped policy (vsearch_core/agents/shipped/metrics.json), measured on the test levels."""

    name: str
    env: str
    agent: str
    env_steps: int
    wall_hours: float | None
    sampled: dict[str, Stat]
    """sampled play: mean ± std over runs of SPL, success and length"""
    argmax: dict[str, Stat] | None
    """argmax play, one run (None where it was not measured)"""
    thesis_length: str
    """the thesis's length in steps (its printed length − 1: it counted the start cell), mean±std"""
    chosen_on: str | None
    curve: str | None
    """the training and validation curves beside the thesis's reference run, a PNG URL"""
    lengths: str | None = None
    """its episode lengths beside the baselines' on validation levels (`vsearch plot lengths`), a PNG
    URL, where the campaign drew one"""


def _policy_figure(name: str, kind: Literal["curves", "lengths"] = "curves") -> Path | None:
    from vsearch_core.agents.policy import SHIPPED_DIR

    path = SHIPPED_DIR / f"{kind}_{name}.png"
    return path if CURVE_NAME.fullmatch(name) and path.is_file() else None


@router.get("/policies", response_model=list[PolicyRow])
def policies() -> list[PolicyRow]:
    """The shipped agents: env steps, wall hours, sampled and argmax test metrics, and their curves."""
    import json

    from vsearch_core.agents.policy import SHIPPED_DIR
    from vsearch_core.research.campaign import AGENT_ROWS, thesis_text

    path = SHIPPED_DIR / "metrics.json"
    metrics = json.loads(path.read_text()) if path.is_file() else {}
    rows = []
    for env, agent in AGENT_ROWS:
        name = f"{env}_{agent}"
        m = metrics.get(name)
        if m is None:
            continue
        stats = lambda block: {k: Stat(**block[k]) for k in table_rules.METRICS}  # noqa: E731
        wall = m.get("wall_seconds")
        rows.append(PolicyRow(
            name=name, env=env, agent=agent, env_steps=int(m["env_steps"]),
            wall_hours=None if wall is None else round(float(wall) / 3600, 2),
            sampled=stats(m["test"]), argmax=stats(m["test_argmax"]) if "test_argmax" in m else None,
            thesis_length=thesis_text(env, agent)["length"], chosen_on=m.get("chosen_on"),
            curve=f"/api/results/policies/{name}.png" if _policy_figure(name) else None,
            lengths=f"/api/results/policies/{name}/lengths.png" if _policy_figure(name, "lengths") else None,
        ))
    return rows


@router.get("/policies/{name}.png", response_class=Response,
            responses={200: {"content": {"image/png": {}}, "description": "a PNG image"}})
def policy_curve(name: str):
    """A shipped policy's curves beside the reference run, listed by GET /api/results/policies."""
    path = _policy_figure(name)
    if path is None:
        raise HTTPException(404, "no such policy curve")
    return FileResponse(path, media_type="image/png")


@router.get("/policies/{name}/lengths.png", response_class=Response,
            responses={200: {"content": {"image/png": {}}, "description": "a PNG image"}})
def policy_lengths(name: str):
    """A shipped policy's episode lengths beside the baselines', listed by GET /api/results/policies."""
    path = _policy_figure(name, "lengths")
    if path is None:
        raise HTTPException(404, "no lengths figure for this policy")
    return FileResponse(path, media_type="image/png")

"""The Table-4.1-style results: finished evaluations, human rows from studies, the thesis's numbers."""

from __future__ import annotations

import re
from pathlib import Path

from fastapi import APIRouter, HTTPException, Response
from fastapi.responses import FileResponse
from sqlalchemy import select

from vsearch_core.baselines import BASELINES
from vsearch_core.envs.specs import DEFAULT_GRIDS

from .. import models
from ..deps import SessionDep, SettingsDep
from ..schemas import Results, ResultRow, Stat
from ..study_store import human_row

router = APIRouter(prefix="/results", tags=["results"])
CURVE_NAME = re.compile(r"^[A-Za-z0-9_.-]{1,200}$")

# SPEC §6 (thesis Table 4.1): env, agent, (SPL mean, std), (success mean, std), (length mean, std)
THESIS_TABLE = [
    ("gaussian", "random", (0.06, 0.01), (0.92, 0.06), (369.07, 24.93)),
    ("gaussian", "greedy", (0.17, 0.00), (1.00, 0.0), (147.12, 2.38)),
    ("gaussian", "exhaustive", (0.21, 0.00), (1.00, 0.0), (83.37, 2.88)),
    ("gaussian", "handcrafted", (0.33, 0.00), (1.00, 0.0), (65.20, 1.41)),
    ("gaussian", "human", (0.23, 0.03), (1.00, 0.0), (80.97, 13.49)),
    ("gaussian", "temporal", (0.24, 0.03), (0.99, 0.01), (101.25, 13.32)),
    ("gaussian", "spatial", (0.29, 0.02), (0.99, 0.01), (72.16, 5.97)),
    ("terrain", "random", (0.06, 0.01), (0.89, 0.04), (366.05, 26.96)),
    ("terrain", "greedy", (0.17, 0.01), (1.00, 0.0), (141.01, 2.31)),
    ("terrain", "exhaustive", (0.22, 0.00), (1.00, 0.0), (84.11, 0.84)),
    ("terrain", "human", (0.26, 0.02), (1.00, 0.0), (76.73, 5.33)),
    ("terrain", "temporal", (0.25, 0.02), (1.00, 0.01), (103.76, 11.69)),
    ("terrain", "spatial", (0.27, 0.01), (1.00, 0.0), (79.60, 6.88)),
    ("camera", "random", (0.04, 0.00), (0.62, 0.03), (545.09, 56.25)),
    ("camera", "greedy", (0.12, 0.01), (0.97, 0.01), (255.60, 10.44)),
    ("camera", "exhaustive", (0.37, 0.00), (1.00, 0.0), (67.03, 0.00)),
    ("camera", "human", (0.68, 0.08), (1.00, 0.0), (38.10, 5.72)),
    ("camera", "temporal", (0.70, 0.02), (1.00, 0.0), (42.36, 2.05)),
    ("camera", "spatial", (0.66, 0.03), (1.00, 0.0), (42.90, 1.73)),
]


def kind_of(agent: str) -> str:
    return "human" if agent == "human" else "baseline" if agent in BASELINES else "agent"


def thesis_rows() -> list[ResultRow]:
    return [
        ResultRow(env=env, agent=agent, kind=kind_of(agent), spl=Stat(mean=s[0], std=s[1]),
                  success=Stat(mean=k[0], std=k[1]), length=Stat(mean=l[0], std=l[1]), runs=3, episodes=100,
                  source="thesis Table 4.1")
        for env, agent, s, k, l in THESIS_TABLE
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


@router.get("", response_model=Results)
def results(session: SessionDep, settings: SettingsDep) -> Results:
    """Our rows (the best-covered finished evaluation per env × agent, and humans per study) beside the thesis's."""
    best: dict[tuple[str, str], models.Evaluation] = {}
    for e in session.scalars(select(models.Evaluation).where(models.Evaluation.status == "done")
                             .order_by(models.Evaluation.finished_at)):
        key = (env_label(e.env, (e.grid_h, e.grid_w)), e.agent)
        old = best.get(key)
        if old is None or e.episodes * e.runs >= old.episodes * old.runs:
            best[key] = e
    rows = []
    for (env, agent), e in sorted(best.items()):
        m = e.metrics or {}
        rows.append(ResultRow(env=env, agent=agent, kind=kind_of(agent), spl=Stat(**m["spl"]),
                              success=Stat(**m["success"]), length=Stat(**m["length"]), runs=e.runs,
                              episodes=e.episodes, source=f"evaluation {e.id}"))
    for study in session.scalars(select(models.Study).order_by(models.Study.slug)):
        row = human_row(session, study)
        if row is not None:
            rows.append(ResultRow(env=env_label(row["env"], tuple(study.protocol["grid"])), agent="human", kind="human",
                                  spl=Stat(**row["spl"]), success=Stat(**row["success"]), length=Stat(**row["length"]),
                                  runs=row["runs"], episodes=row["episodes"], source=f"study {study.slug}"))
    curves = [f"/api/results/curves/{name}.png" for name in curve_files(settings.runs_dir)]
    return Results(rows=rows, thesis=thesis_rows(), curves=curves)


@router.get("/curves/{name}.png", response_class=Response,
            responses={200: {"content": {"image/png": {}}, "description": "a PNG image"}})
def curve(name: str, settings: SettingsDep):
    """A learning-curve PNG listed by GET /api/results."""
    path = curve_files(settings.runs_dir).get(name) if CURVE_NAME.fullmatch(name) else None
    if path is None:
        raise HTTPException(404, "no such learning curve")
    return FileResponse(path, media_type="image/png")

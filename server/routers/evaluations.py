"""Evaluation jobs: POST one (agent × env × test levels × runs), then poll its progress and metrics."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException
from sqlalchemy import select

from vsearch_core.envs.specs import make_spec

from .. import models
from ..deps import DbDep, JobsDep, SessionDep, SettingsDep
from ..players import resolve_agent
from ..schemas import EvaluationAccepted, EvaluationCreate, EvaluationPublic, Progress, ReplayRef
from .episodes import grid_arg

router = APIRouter(prefix="/evaluations", tags=["evaluations"])


def evaluation_public(e: models.Evaluation) -> EvaluationPublic:
    return EvaluationPublic(
        id=e.id, env=e.env, grid=[e.grid_h, e.grid_w], agent=e.agent, episodes=e.episodes, runs=e.runs,
        status=e.status, progress=Progress(done=e.done, total=e.total), metrics=e.metrics, error=e.error,
        created_at=e.created_at, finished_at=e.finished_at,
    )


@router.post("", status_code=202, response_model=EvaluationAccepted)
def create_evaluation(body: EvaluationCreate, db: DbDep, session: SessionDep, jobs: JobsDep,
                      settings: SettingsDep) -> EvaluationAccepted:
    """Queue an evaluation on the first `episodes` held-out test levels; it runs in the background."""
    spec = make_spec(body.env, grid_arg(body.grid))
    resolve_agent(session, settings.resolved_data_dir(), body.agent, spec)  # a bad agent is a 422 now, not a failed job
    job = models.Evaluation(
        id=models.new_id(), env=spec.name, grid_h=spec.grid[0], grid_w=spec.grid[1], agent=body.agent,
        episodes=body.episodes, runs=body.runs, seed=body.seed, deterministic=body.deterministic,
        status="queued", done=0, total=body.episodes * body.runs, created_at=models.utcnow(),
    )
    with db.writing():
        session.add(job)
        session.commit()
    jobs.submit(job.id)
    return EvaluationAccepted(id=job.id, status=job.status)


@router.get("", response_model=list[EvaluationPublic])
def list_evaluations(session: SessionDep) -> list[EvaluationPublic]:
    rows = session.scalars(select(models.Evaluation).order_by(models.Evaluation.created_at.desc()).limit(500))
    return [evaluation_public(e) for e in rows]


@router.get("/{evaluation_id}", response_model=EvaluationPublic)
def get_evaluation(evaluation_id: str, session: SessionDep) -> EvaluationPublic:
    e = session.get(models.Evaluation, evaluation_id)
    if e is None:
        raise HTTPException(404, "no such evaluation")
    return evaluation_public(e)


@router.get("/{evaluation_id}/replays", response_model=list[ReplayRef])
def evaluation_replays(evaluation_id: str, session: SessionDep) -> list[ReplayRef]:
    """The replay of every episode the job has played so far (run by run, in level order)."""
    if session.get(models.Evaluation, evaluation_id) is None:
        raise HTTPException(404, "no such evaluation")
    ids = session.scalars(select(models.Replay.id).where(models.Replay.evaluation_id == evaluation_id)
                          .order_by(models.Replay.run, models.Replay.level))
    return [ReplayRef(id=i, url=f"/replays/{i}") for i in ids]

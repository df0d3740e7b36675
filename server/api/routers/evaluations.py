"""Evaluation jobs: POST one (agent × env × test levels × runs), then poll its progress and metrics."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Request
from sqlalchemy import func, select

from server.api.deps import DbDep, JobsDep, SessionDep, SettingsDep, is_admin
from server.api.security import client_key
from server.core import models
from server.core.errors import Busy, Invalid, RateLimited
from server.schemas import EvaluationAccepted, EvaluationCreate, EvaluationPublic, Progress, ReplayRef
from server.services.episodes import play_spec
from server.services.jobs import lane_of
from server.services.players import check_agent

router = APIRouter(prefix="/evaluations", tags=["evaluations"])


def evaluation_public(e: models.Evaluation) -> EvaluationPublic:
    return EvaluationPublic(
        id=e.id, env=e.env, grid=[e.grid_h, e.grid_w], agent=e.agent, episodes=e.episodes, runs=e.runs,
        status=e.status, progress=Progress(done=e.done, total=e.total), metrics=e.metrics, error=e.error,
        created_at=e.created_at, finished_at=e.finished_at,
    )


UNFINISHED = ("queued", "running")
ANONYMOUS_JOB = (models.Evaluation.client != "admin", models.Evaluation.study_id.is_(None))


def episodes_per_second(session) -> float | None:
    """How fast this server has been playing evaluation episodes: its last 20 finished jobs."""
    E = models.Evaluation
    rows = session.execute(select(E.total, E.started_at, E.finished_at).where(
        E.status == "done", E.started_at.is_not(None), E.finished_at.is_not(None))
        .order_by(E.finished_at.desc()).limit(20)).all()
    seconds = sum((f - s).total_seconds() for _, s, f in rows)
    return sum(t for t, _, _ in rows) / seconds if rows and seconds > 0 else None


def seconds_until_one_ends(session, *where) -> float:
    """When one of the unfinished jobs matching `where` should be done, at the recent pace (30 s unknown)."""
    E = models.Evaluation
    left = session.execute(select(E.total - E.done).where(E.status.in_(UNFINISHED), *where)
                           .order_by(E.status.desc(), (E.total - E.done))).scalars().first()  # running first
    rate = episodes_per_second(session)
    if left is None or rate is None:
        return 30.0
    return min(3600.0, max(1.0, left / rate))


@router.post("", status_code=202, response_model=EvaluationAccepted,
             responses={422: {"description": "an anonymous evaluation over evaluation_max_runs episodes x runs"},
                        429: {"description": "this client has too many unfinished evaluations (Retry-After)"},
                        503: {"description": "the anonymous evaluation queue is full (Retry-After)"}})
def create_evaluation(body: EvaluationCreate, request: Request, db: DbDep, session: SessionDep, jobs: JobsDep,
                      settings: SettingsDep) -> EvaluationAccepted:
    """Queue an evaluation on the first `episodes` held-out test levels; it runs in the background.

    With the admin token there is no quota, and the job runs in the admin's own lane, never behind
    anonymous work. Without it, episodes x runs may be at most `evaluation_max_runs` (422), a client
    may have `evaluations_per_client` unfinished jobs (429), and no job is accepted while
    `evaluation_queue` anonymous jobs wait (503); both refusals carry Retry-After: when, at the pace
    of the last finished jobs, one of the jobs in the way should be done.
    """
    spec = play_spec(body, is_admin=is_admin(request), settings=settings)
    admin = is_admin(request)
    if not admin and body.episodes * body.runs > settings.evaluation_max_runs:
        raise Invalid(f"an evaluation without the admin token plays at most {settings.evaluation_max_runs} episodes "
                      f"(episodes x runs); {body.episodes} x {body.runs} = {body.episodes * body.runs}")
    check_agent(session, settings.resolved_data_dir(), body.agent, spec)  # a bad agent is a 422 now, not a failed job
    client = "admin" if admin else client_key(request)
    if not admin:
        count = select(func.count()).select_from(models.Evaluation)
        waiting = session.scalar(count.where(models.Evaluation.status == "queued", *ANONYMOUS_JOB)) or 0
        if waiting >= settings.evaluation_queue:
            raise Busy(f"the anonymous evaluation queue is full ({waiting} jobs waiting); retry later",
                       seconds_until_one_ends(session, *ANONYMOUS_JOB))
        mine = session.scalar(count.where(models.Evaluation.client == client,
                                          models.Evaluation.status.in_(UNFINISHED))) or 0
        if mine >= settings.evaluations_per_client:
            raise RateLimited(f"this client already has {mine} unfinished evaluations (at most "
                              f"{settings.evaluations_per_client}); wait for one to finish",
                              seconds_until_one_ends(session, models.Evaluation.client == client))
    job = models.Evaluation(
        id=models.new_id(), env=spec.name, grid_h=spec.grid[0], grid_w=spec.grid[1], agent=body.agent,
        episodes=body.episodes, runs=body.runs, seed=body.seed, deterministic=body.deterministic,
        status="queued", done=0, total=body.episodes * body.runs, created_at=models.utcnow(), client=client,
    )
    with db.transaction(session):
        session.add(job)
    jobs.submit(job.id, lane_of(client, None))
    return EvaluationAccepted(id=job.id, status=job.status)


def visible(session, request: Request, e: models.Evaluation | None) -> bool:
    """Evaluations on a study's levels are the admin's, until the study is published."""
    if e is None:
        return False
    if e.study_id is None or is_admin(request):
        return True
    study = session.get(models.Study, e.study_id)
    return study is not None and study.published


@router.get("", response_model=list[EvaluationPublic])
def list_evaluations(request: Request, session: SessionDep) -> list[EvaluationPublic]:
    rows = session.scalars(select(models.Evaluation).order_by(models.Evaluation.created_at.desc()).limit(500))
    return [evaluation_public(e) for e in rows if visible(session, request, e)]


@router.get("/{evaluation_id}", response_model=EvaluationPublic)
def get_evaluation(evaluation_id: str, request: Request, session: SessionDep) -> EvaluationPublic:
    e = session.get(models.Evaluation, evaluation_id)
    if not visible(session, request, e):
        raise HTTPException(404, "no such evaluation")
    return evaluation_public(e)


@router.get("/{evaluation_id}/replays", response_model=list[ReplayRef])
def evaluation_replays(evaluation_id: str, request: Request, session: SessionDep) -> list[ReplayRef]:
    """The replay of every episode the job has played so far (run by run, in level order)."""
    if not visible(session, request, session.get(models.Evaluation, evaluation_id)):
        raise HTTPException(404, "no such evaluation")
    ids = session.scalars(select(models.Replay.id).where(models.Replay.evaluation_id == evaluation_id)
                          .order_by(models.Replay.run, models.Replay.level))
    return [ReplayRef(id=i, url=f"/replays/{i}") for i in ids]

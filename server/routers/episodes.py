"""Episodes over the API: create one on (env, level), step it by seq, or have an agent play it."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Response
from sqlalchemy import select

from vsearch_core.engine import Action
from vsearch_core.envs.specs import make_spec
from vsearch_core.metrics import spl_term
from vsearch_core.viz import encode_png

from .. import models
from ..deps import DbDep, LivesDep, SessionDep, SettingsDep
from ..live import apply_step, current_view, start_episode
from ..players import play_agent, record_to_rows, resolve_agent
from ..schemas import EpisodeCreate, EpisodeMetrics, EpisodePublic, StepCreate, StepPublic, StepRecord

router = APIRouter(prefix="/episodes", tags=["episodes"])
PNG = {"content": {"image/png": {}}, "description": "a PNG image"}


def grid_arg(grid) -> tuple[int, int] | int | None:
    return tuple(grid) if isinstance(grid, list) else grid


def episode_public(e: models.Episode) -> EpisodePublic:
    done = e.done
    metrics = None
    if done:
        success = e.terminated
        metrics = EpisodeMetrics(steps=e.step, success=success, shortest=e.shortest,
                                 spl=spl_term(success, e.step, e.shortest), found=e.found)
    return EpisodePublic(
        id=e.id, env=e.env, grid=[e.grid_h, e.grid_w], level=e.level, agent=e.agent, position=[e.row, e.col],
        step=e.step, found=e.found, targets=e.num_targets, done=done, terminated=e.terminated, truncated=e.truncated,
        target_cells=e.target_cells if done else None, replay_id=e.replay_id, metrics=metrics,
    )


API_KINDS = ("api", "agent")  # participants' episodes are reachable only through /api/session


def api_episode(session, episode_id: str) -> models.Episode:
    e = session.get(models.Episode, episode_id)
    if e is None or e.kind not in API_KINDS:
        raise HTTPException(404, "no such episode")
    return e


@router.post("", status_code=201, response_model=EpisodePublic)
def create_episode(body: EpisodeCreate, db: DbDep, session: SessionDep, lives: LivesDep, settings: SettingsDep) -> EpisodePublic:
    """Start an episode on (env, level); with `agent`, that agent plays it to the end right now."""
    spec = make_spec(body.env, grid_arg(body.grid))
    if body.agent is None:
        episode, engine = start_episode(spec, body.level, kind="api")
        with db.writing():
            session.add(episode)
            session.commit()
        lives.put(episode.id, engine)
        return episode_public(episode)
    policy = resolve_agent(session, settings.resolved_data_dir(), body.agent, spec, seed=body.seed,
                           deterministic=body.deterministic)
    record = play_agent(spec, policy, body.level, body.seed)
    episode, steps, replay = record_to_rows(spec, record, body.agent)
    with db.writing():
        session.add(episode)
        session.flush()
        session.add_all(steps)
        session.add(replay)
        session.commit()
    return episode_public(episode)


@router.get("/{episode_id}", response_model=EpisodePublic)
def get_episode(episode_id: str, session: SessionDep) -> EpisodePublic:
    return episode_public(api_episode(session, episode_id))


@router.get("/{episode_id}/view.png", response_class=Response, responses={200: PNG})
def episode_view(episode_id: str, session: SessionDep, lives: LivesDep) -> Response:
    """The current 64×64 view."""
    e = api_episode(session, episode_id)
    return Response(encode_png(current_view(session, lives, e)), media_type="image/png",
                    headers={"Cache-Control": "no-store"})


@router.post("/{episode_id}/steps", response_model=StepPublic)
def step_episode(episode_id: str, body: StepCreate, db: DbDep, session: SessionDep, lives: LivesDep) -> StepPublic:
    """One action; `seq` must be the steps so far plus one. Re-sending the last seq returns its stored answer."""
    _, step = apply_step(db, session, lives, episode_id, body.seq, body.action, body.client_ts, kinds=API_KINDS)
    return StepPublic(seq=step.seq, position=[step.row, step.col], reward=step.reward, found=step.found,
                      step=step.seq, terminated=step.terminated, truncated=step.truncated)


@router.get("/{episode_id}/steps", response_model=list[StepRecord])
def list_steps(episode_id: str, session: SessionDep) -> list[StepRecord]:
    """Every committed step of an episode, in seq order."""
    api_episode(session, episode_id)
    rows = session.scalars(select(models.Step).where(models.Step.episode_id == episode_id).order_by(models.Step.seq))
    return [StepRecord(seq=s.seq, action=Action(s.action).name, position=[s.row, s.col], found=s.found,
                       server_ts=s.server_ts, client_ts=s.client_ts) for s in rows]

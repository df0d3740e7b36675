"""Episodes over the API: create one on (env, level), step it by seq, or have an agent play it."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Request, Response
from fastapi.concurrency import run_in_threadpool
from sqlalchemy import insert, select

from vsearch_core.engine import Action
from vsearch_core.envs.specs import STUDY_LEVEL_START, EnvSpec, make_spec
from vsearch_core.metrics import spl_term
from vsearch_core.viz import encode_png

from .. import models
from ..deps import ComputeDep, DbDep, LivesDep, SessionDep, SettingsDep, is_admin
from ..limits import client_key
from ..live import apply_step, current_view, start_episode
from ..players import check_agent
from ..schemas import EpisodeCreate, EpisodeMetrics, EpisodePublic, StepCreate, StepPublic, StepRecord
from ..study_store import level_is_private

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


def play_spec(body, request: Request, settings) -> EnvSpec:
    """The env spec a request asks for; grids with a side over `public_grid_max` need the admin token."""
    spec = make_spec(body.env, grid_arg(body.grid))
    if max(spec.grid) > settings.public_grid_max and not is_admin(request):
        raise HTTPException(422, f"grid {spec.grid[0]}x{spec.grid[1]} is larger than {settings.public_grid_max} on a "
                                 "side; larger grids need the admin token")
    return spec


def _limit_episodes(request: Request) -> None:
    if not is_admin(request):
        request.app.state.episode_buckets.check(client_key(request), "episodes from this client")


@router.post("", status_code=201, response_model=EpisodePublic,
             responses={429: {"description": "this client's episode quota is spent (Retry-After)"},
                        503: {"description": "the agent players are busy (Retry-After)"}})
async def create_episode(body: EpisodeCreate, request: Request, db: DbDep, session: SessionDep, lives: LivesDep,
                         settings: SettingsDep, compute: ComputeDep) -> EpisodePublic:
    """Start an episode on (env, level); with `agent`, that agent plays it to the end now (in the agent pool)."""
    spec = play_spec(body, request, settings)
    if body.level >= STUDY_LEVEL_START and not is_admin(request) and level_is_private(session, body.level):
        raise HTTPException(403, "levels from 2**62 up belong to human studies and are private; "
                                 "play a training level, or a test level (from 1000000000)")
    _limit_episodes(request)
    if body.agent is None:
        return await run_in_threadpool(_start_api_episode, spec, body.level, db, session, lives)
    rows = await compute.play(spec.name, tuple(spec.grid), body.agent, None, body.level, body.seed, body.deterministic,
                              check=lambda: check_agent(session, settings.resolved_data_dir(), body.agent, spec))
    return await run_in_threadpool(_store_agent_episode, rows, db, session)


def _start_api_episode(spec, level: int, db, session, lives) -> EpisodePublic:
    episode, engine = start_episode(spec, level, kind="api")
    with db.transaction(session):
        session.add(episode)
    lives.put(episode.id, engine)
    return episode_public(episode)


def _store_agent_episode(rows: dict, db, session) -> EpisodePublic:
    episode = models.Episode(**rows["episode"])
    with db.transaction(session):
        session.add(episode)
        session.flush()
        session.execute(insert(models.Step.__table__), [{k: v for k, v in s.items() if k != "id"} for s in rows["steps"]])
        session.add(models.Replay(**rows["replay"]))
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

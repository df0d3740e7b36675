"""Episodes over the API: their public shape, which spec a request may play, quotas, and storing agent episodes."""

from __future__ import annotations

from fastapi import HTTPException, Request
from sqlalchemy import insert

from vsearch_core.envs.specs import EnvSpec, make_spec
from vsearch_core.metrics import spl_term

from .. import models
from ..deps import is_admin
from ..limits import client_key
from ..schemas import EpisodeMetrics, EpisodePublic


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


def limit_episodes(request: Request) -> None:
    if not is_admin(request):
        request.app.state.episode_buckets.check(client_key(request), "episodes from this client")


def store_agent_episode(rows: dict, db, session) -> EpisodePublic:
    episode = models.Episode(**rows["episode"])
    with db.transaction(session):
        session.add(episode)
        session.flush()
        session.execute(insert(models.Step.__table__), [{k: v for k, v in s.items() if k != "id"} for s in rows["steps"]])
        session.add(models.Replay(**rows["replay"]))
    return episode_public(episode)

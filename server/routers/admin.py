"""Admin monitoring: participants and their current episode, targets included (test oracles)."""

from __future__ import annotations

import os
from typing import Annotated

from fastapi import APIRouter, HTTPException, Path, Query, Request
from sqlalchemy import select

from .. import models
from ..deps import AdminDep, SessionDep
from ..schemas import AdminEpisode, ParticipantAdmin
from ..study_store import study_by_slug
from .session import current_episode

router = APIRouter(prefix="/admin", tags=["admin"])


@router.get("/participants", response_model=list[ParticipantAdmin])
def participants(_: AdminDep, session: SessionDep,
                 study: Annotated[str | None, Query(max_length=64)] = None) -> list[ParticipantAdmin]:
    q = select(models.Participant, models.Study.slug).join(models.Study, models.Study.id == models.Participant.study_id)
    if study is not None:
        q = q.where(models.Participant.study_id == study_by_slug(session, study).id)
    return [ParticipantAdmin(participant_id=p.id, pid=p.pid, claimed_pid=p.claimed_pid, study=slug, phase=p.phase, practice_index=p.practice_index,
                             trial_index=p.trial_index, created_at=p.created_at, completed_at=p.completed_at,
                             completion_code=p.completion_code)
            for p, slug in session.execute(q.order_by(models.Participant.created_at))]


@router.get("/stats")
def stats(_: AdminDep, request: Request) -> dict:
    """This worker process's bounded resources: live engines, the agent pool, resident memory."""
    lives = request.app.state.lives
    compute = request.app.state.compute
    rss = 0
    try:
        with open("/proc/self/status") as f:
            rss = next((int(line.split()[1]) * 1024 for line in f if line.startswith("VmRSS:")), 0)
    except OSError:
        pass
    return {
        "pid": os.getpid(),
        "rss_bytes": rss,
        "live": {"engines": len(lives), "bytes": lives.nbytes, "max_bytes": lives.max_bytes,
                 "max_engines": lives.capacity},
        "agents": {"workers": compute.workers, "in_flight": compute.in_flight, "queue_limit": compute.queue_limit,
                   "processes": compute.process_ids()},
    }


@router.get("/participants/{participant_id}/episode", response_model=AdminEpisode)
def participant_episode(participant_id: Annotated[str, Path(max_length=32)], _: AdminDep,
                        session: SessionDep) -> AdminEpisode:
    """The participant's current episode with its level and target cells."""
    participant = session.get(models.Participant, participant_id)
    if participant is None:
        raise HTTPException(404, "no such participant")
    e = current_episode(session, participant)
    if e is None:
        raise HTTPException(404, f"the participant has no open episode (phase {participant.phase!r})")
    return AdminEpisode(episode_id=e.id, participant_id=participant.id, kind=e.kind, index=e.index, level=e.level,
                        position=[e.row, e.col], step=e.step, found=e.found, done=e.done, target_cells=e.target_cells)

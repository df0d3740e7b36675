"""Admin monitoring: participants and their current episode, targets included (test oracles)."""

from __future__ import annotations

import os
from typing import Annotated

from fastapi import APIRouter, Path, Query, Request

from server.api.deps import AdminDep, DbDep, JobsDep, SessionDep, SettingsDep, Slug
from server.schemas import (
    AdminEpisode,
    EvaluationAccepted,
    ParticipantAdmin,
    ParticipantStatusUpdate,
    StudyAdmin,
    StudyEvaluationCreate,
    StudyPublish,
    StudyState,
)
from server.services import admin as service

router = APIRouter(prefix="/admin", tags=["admin"])
ParticipantId = Annotated[str, Path(max_length=32)]


@router.get("/participants", response_model=list[ParticipantAdmin])
def participants(_: AdminDep, db: DbDep, session: SessionDep,
                 study: Annotated[str | None, Query(max_length=64)] = None) -> list[ParticipantAdmin]:
    """Every participant (of one study), with status, condition and automatic quality flags to review
    (participants idle past the place timeout are marked timed_out first)."""
    return service.list_participants(session, study, db)


@router.post("/participants/{participant_id}/status", response_model=ParticipantAdmin)
def participant_status(participant_id: ParticipantId, body: ParticipantStatusUpdate,
                       _: AdminDep, db: DbDep, session: SessionDep) -> ParticipantAdmin:
    """Exclude a participant from the human rows (with a reason), or restore them."""
    return service.change_status(db, session, participant_id, body.status, body.reason)


@router.post("/participants/{participant_id}/reset", response_model=ParticipantAdmin)
def participant_reset(participant_id: ParticipantId, _: AdminDep, db: DbDep, session: SessionDep) -> ParticipantAdmin:
    """Delete a participant's data and send them back to consent (a test run, or a broken session)."""
    return service.reset_participant(db, session, participant_id)


@router.delete("/participants/{participant_id}/data")
def participant_delete_data(participant_id: ParticipantId, _: AdminDep, db: DbDep, session: SessionDep) -> dict:
    """Delete a participant's data on their request; the row stays, marked withdrawn, so counts stay right."""
    return service.withdraw_participant(db, session, participant_id)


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
        "live": {**lives.stats(), "max_bytes": lives.max_bytes, "max_engines": lives.capacity,
                 "anonymous_max_bytes": lives.anonymous_max_bytes},
        "agents": {"workers": compute.workers, "in_flight": compute.in_flight, "queue_limit": compute.queue_limit,
                   "processes": compute.process_ids(), "recycled": compute.recycled},
    }


@router.get("/participants/{participant_id}/episode", response_model=AdminEpisode)
def participant_episode(participant_id: ParticipantId, _: AdminDep, session: SessionDep) -> AdminEpisode:
    """The participant's current episode with its level and target cells."""
    return service.open_episode(session, participant_id)


@router.post("/studies/{slug}/state", response_model=StudyAdmin)
def study_state(slug: Slug, body: StudyState, _: AdminDep, db: DbDep, session: SessionDep) -> StudyAdmin:
    """Open a study to new participants, or close it (those already in it can finish)."""
    return service.set_study_state(db, session, slug, body.state)


@router.post("/studies/{slug}/publish", response_model=StudyAdmin)
def study_publish(slug: Slug, body: StudyPublish, _: AdminDep, db: DbDep, session: SessionDep) -> StudyAdmin:
    """Publish the study's trial levels (once the study is over), or make them private again."""
    return service.set_study_published(db, session, slug, body.published)


@router.post("/studies/{slug}/evaluations", status_code=202, response_model=EvaluationAccepted)
def study_evaluation(slug: Slug, body: StudyEvaluationCreate, _: AdminDep, db: DbDep, session: SessionDep,
                     jobs: JobsDep, settings: SettingsDep) -> EvaluationAccepted:
    """Evaluate an agent on the study's own trial levels, to compare it with the study's participants."""
    return service.queue_study_evaluation(db, session, jobs, settings, slug, body.agent, body.runs, seed=body.seed,
                                          deterministic=body.deterministic)


@router.get("/studies/{slug}/compare")
def study_compare(slug: Slug, _: AdminDep, session: SessionDep) -> dict:
    """Humans and agents on the study's levels: the human row, each agent evaluation's metrics, and per level
    the participants' and agents' replays (for /replays/compare)."""
    return service.study_comparison(session, slug)

"""Studies in the database: creating them from protocol text, reading them back, and export rows."""

from __future__ import annotations

from typing import Any

from fastapi import HTTPException
from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from studies.analysis import TrialOutcome, human_summary
from studies.assignment import assign
from studies.protocol import Protocol, parse_protocol
from vsearch_core.engine import Action
from vsearch_core.metrics import spl_term

from . import models
from .db import Database


class StudyExists(Exception):
    pass


def create_study(db: Database, session: Session, text: str) -> models.Study:
    """Validate protocol text and store it as a new study; StudyExists if the slug is taken."""
    protocol = parse_protocol(text)
    if session.scalar(select(models.Study.id).where(models.Study.slug == protocol.slug)) is not None:
        raise StudyExists(protocol.slug)
    study = models.Study(slug=protocol.slug, title=protocol.title, protocol_toml=text, protocol=protocol.to_dict())
    try:
        with db.writing():
            session.add(study)
            session.commit()
    except IntegrityError:
        session.rollback()
        raise StudyExists(protocol.slug) from None
    return study


def protocol_of(study: models.Study) -> Protocol:
    return Protocol.from_dict(study.protocol)


def study_by_slug(session: Session, slug: str) -> models.Study:
    study = session.scalar(select(models.Study).where(models.Study.slug == slug))
    if study is None:
        raise HTTPException(404, f"no study {slug!r}")
    return study


def study_counts(session: Session, study: models.Study) -> dict[str, int]:
    q = select(func.count()).select_from(models.Participant).where(models.Participant.study_id == study.id)
    return {
        "participants": session.scalar(q) or 0,
        "completed": session.scalar(q.where(models.Participant.completed_at.is_not(None))) or 0,
        "trials_done": session.scalar(q.where(models.Participant.trials_done_at.is_not(None))) or 0,
    }


def finished_trials(session: Session, study: models.Study) -> list[TrialOutcome]:
    """Trials of participants who finished every trial (the human rows use only those)."""
    rows = session.execute(
        select(models.Episode.participant_id, models.Episode.terminated, models.Episode.step, models.Episode.shortest)
        .join(models.Participant, models.Participant.id == models.Episode.participant_id)
        .where(models.Participant.study_id == study.id, models.Participant.trials_done_at.is_not(None),
               models.Episode.kind == "trial")
    )
    return [TrialOutcome(participant=p, success=bool(t), steps=s, shortest=l) for p, t, s, l in rows]


def human_row(session: Session, study: models.Study) -> dict | None:
    protocol = protocol_of(study)
    return human_summary(protocol.env, finished_trials(session, study), len(protocol.trial_levels))


def export_tables(session: Session, study: models.Study) -> dict[str, list[dict[str, Any]]]:
    """Every row of a study as plain dicts: participants, episodes, steps, events."""
    protocol = protocol_of(study)
    people = list(session.scalars(select(models.Participant).where(models.Participant.study_id == study.id)
                                  .order_by(models.Participant.created_at)))
    ids = [p.id for p in people]
    participants = []
    for p in people:
        order = assign(protocol, p.order_seed)
        participants.append({
            "participant_id": p.id, "pid": p.pid, "study": study.slug, "phase": p.phase, "order_seed": p.order_seed,
            "practice_order": order.practice, "trial_order": order.trials, "created_at": p.created_at,
            "consent_at": p.consent_at, "instructions_at": p.instructions_at, "trials_done_at": p.trials_done_at,
            "completed_at": p.completed_at, "completion_code": p.completion_code, "answers": p.answers,
        })
    episodes, steps, events = [], [], []
    if ids:
        eps = list(session.scalars(select(models.Episode).where(models.Episode.participant_id.in_(ids))
                                   .order_by(models.Episode.created_at)))
        for e in eps:
            success = e.terminated
            episodes.append({
                "episode_id": e.id, "participant_id": e.participant_id, "kind": e.kind, "index": e.index, "env": e.env,
                "grid": [e.grid_h, e.grid_w], "level": e.level, "start": [e.start_row, e.start_col],
                "target_cells": e.target_cells, "steps": e.step, "found": e.found, "num_targets": e.num_targets,
                "success": success, "truncated": e.truncated, "shortest": e.shortest,
                "spl": spl_term(success, e.step, e.shortest) if e.done else None,
                "created_at": e.created_at, "finished_at": e.finished_at,
            })
        owner = {e.id: e.participant_id for e in eps}
        if owner:
            for s in session.scalars(select(models.Step).where(models.Step.episode_id.in_(list(owner)))
                                     .order_by(models.Step.episode_id, models.Step.seq)):
                steps.append({
                    "episode_id": s.episode_id, "participant_id": owner[s.episode_id], "seq": s.seq,
                    "action": Action(s.action).name, "row": s.row, "col": s.col, "reward": s.reward,
                    "found_now": s.found_now, "found": s.found, "terminated": s.terminated, "truncated": s.truncated,
                    "server_ts": s.server_ts, "client_ts": s.client_ts,
                })
        for ev in session.scalars(select(models.Event).where(models.Event.participant_id.in_(ids)).order_by(models.Event.id)):
            events.append({
                "participant_id": ev.participant_id, "episode_id": ev.episode_id, "type": ev.type,
                "client_ts": ev.client_ts, "server_ts": ev.server_ts, "detail": ev.detail,
            })
    return {"participants": participants, "episodes": episodes, "steps": steps, "events": events}


def human_rows_for_url(db_url: str) -> list[dict]:
    """Human Table-4.1 rows of every study in a database (the `vsearch.human_results` plugin).

    `vsearch reproduce table --db URL` calls this through an entry point, so the core
    reads study results without importing the server.
    """
    db = Database(db_url)
    rows = []
    with db.session() as session:
        for study in session.scalars(select(models.Study).order_by(models.Study.slug)):
            row = human_row(session, study)
            if row is not None:
                rows.append({**row, "agent": "human", "study": study.slug})
    db.engine.dispose()
    return rows

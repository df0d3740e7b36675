"""Studies in the database: creating them from protocol text, reading them back, and export rows."""

from __future__ import annotations

from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import and_, delete, func, or_, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from server.core import models
from server.core.db import Database
from server.core.errors import NotFound
from studies.analysis import TrialOutcome, human_summary
from studies.assignment import assign
from studies.protocol import Protocol, parse_protocol
from vsearch_core.engine import Action
from vsearch_core.envs.specs import STUDY_LEVEL_START
from vsearch_core.metrics import episode_success, spl_term


class StudyExists(Exception):
    pass


def create_study(db: Database, session: Session, text: str) -> models.Study:
    """Validate protocol text and store it as a new study; StudyExists if the slug is taken."""
    protocol = parse_protocol(text).with_private_levels()  # `count` trials: drawn here, once, in secret
    if session.scalar(select(models.Study.id).where(models.Study.slug == protocol.slug)) is not None:
        raise StudyExists(protocol.slug)
    study = models.Study(slug=protocol.slug, title=protocol.title, protocol_toml=text, protocol=protocol.to_dict(),
                         state="open" if protocol.open else "closed")
    try:
        with db.transaction(session):
            session.add(study)
    except IntegrityError:
        session.rollback()
        raise StudyExists(protocol.slug) from None
    return study


def protocol_of(study: models.Study) -> Protocol:
    return Protocol.from_dict(study.protocol)


def study_by_slug(session: Session, slug: str) -> models.Study:
    study = session.scalar(select(models.Study).where(models.Study.slug == slug))
    if study is None:
        raise NotFound(f"no study {slug!r}")
    return study


# A participant's status (models.Participant.status):
#   active     in the flow;                 complete   finished, and counts where the study counts;
#   excluded   taken out by the admin;      withdrawn  left (data deleted or kept, per the protocol);
#   declined   did not consent;             preview    a guest, or anyone in a preview study: never counts;
#   timed_out  idle past the protocol's place_timeout_min after consent: gave its place back.
# A place (toward max_participants) is taken at consent: a join that never consents holds nothing.
LEAVERS = (models.Status.WITHDRAWN, models.Status.DECLINED, models.Status.TIMED_OUT)  # no place, no condition slot
# consented and not over: the phases in which an idle participant times out
IN_PROGRESS = (models.Phase.INSTRUCTIONS, models.Phase.COMPREHENSION, models.Phase.PRACTICE, models.Phase.TRIALS,
               models.Phase.QUESTIONNAIRE)
CLOCKED = (models.Status.ACTIVE, models.Status.PREVIEW)  # statuses whose idle time counts


def idle_cutoff(protocol: Protocol, now: datetime | None = None) -> datetime:
    """A consented participant last seen before this has timed out."""
    return (now or models.utcnow()) - timedelta(minutes=protocol.place_timeout_min)


def idle(study: models.Study, protocol: Protocol, now: datetime | None = None):
    """SQL: this study's participants who are idle past the place timeout but not yet marked timed_out."""
    P = models.Participant
    return and_(P.study_id == study.id, P.consent_at.is_not(None), P.status.in_(CLOCKED), P.phase.in_(IN_PROGRESS),
                func.coalesce(P.seen_at, P.consent_at) < idle_cutoff(protocol, now))


def holding_place(study: models.Study, protocol: Protocol | None = None):
    """SQL: this study's participants who hold a place: consented, not gone, not idle past the timeout."""
    P = models.Participant
    protocol = protocol or protocol_of(study)
    return and_(P.study_id == study.id, P.consent_at.is_not(None), P.status.not_in(LEAVERS),
                ~idle(study, protocol))


def level_is_private(session: Session, level: int) -> bool:
    """Whether a level's scene, replays and agent episodes are hidden from the public.

    Every level of the study range is, unless it is a trial level of a study the admin has published.
    """
    if level < STUDY_LEVEL_START:
        return False
    for protocol in session.scalars(select(models.Study.protocol).where(models.Study.published.is_(True))):
        if level in protocol.get("trial_levels", []):
            return False
    return True


def counts_toward_results(study: models.Study) -> bool:
    return not protocol_of(study).preview


def study_counts(session: Session, study: models.Study) -> dict[str, int]:
    q = select(func.count()).select_from(models.Participant).where(models.Participant.study_id == study.id)
    status = models.Participant.status
    return {
        "participants": session.scalar(q) or 0,
        "completed": session.scalar(q.where(models.Participant.completed_at.is_not(None))) or 0,
        "trials_done": session.scalar(q.where(models.Participant.trials_done_at.is_not(None))) or 0,
        "counting": (session.scalar(q.where(status == models.Status.COMPLETE)) or 0) if counts_toward_results(study) else 0,
        "excluded": session.scalar(q.where(status == models.Status.EXCLUDED)) or 0,
        "withdrawn": session.scalar(q.where(status == models.Status.WITHDRAWN)) or 0,
    }


def places_taken(session: Session, study: models.Study) -> int:
    """Participants holding a place (toward max_participants): consented, and not withdrawn or timed out."""
    return session.scalar(select(func.count()).select_from(models.Participant).where(holding_place(study))) or 0


def place_counts(session: Session, study: models.Study) -> dict[str, int | None]:
    """Places held, free (None without max_participants) and given back by a time-out; joins not consented."""
    protocol = protocol_of(study)
    P = models.Participant
    count = select(func.count()).select_from(P)
    held = session.scalar(count.where(holding_place(study, protocol))) or 0
    timed_out = session.scalar(count.where(P.study_id == study.id, or_(
        P.status == models.Status.TIMED_OUT, idle(study, protocol)))) or 0
    waiting = session.scalar(count.where(P.study_id == study.id, P.consent_at.is_(None),
                                         P.phase == models.Phase.CONSENT)) or 0
    free = None if protocol.max_participants is None else max(0, protocol.max_participants - held)
    return {"places_held": held, "places_free": free, "timed_out": timed_out, "not_consented": waiting}


def join_refusal(session: Session, study: models.Study) -> str | None:
    """Why a new participant cannot join (closed or full), or None."""
    protocol = protocol_of(study)
    if study.state != "open":
        return f"the study {study.slug!r} is closed and takes no new participants"
    if protocol.max_participants is not None and places_taken(session, study) >= protocol.max_participants:
        return f"the study {study.slug!r} is full: it has its {protocol.max_participants} participants"
    return None


def pick_condition(session: Session, study: models.Study, rng_bits: int) -> str | None:
    """Balanced assignment: the condition with the fewest participants holding a place (ties by `rng_bits`).

    Called inside the write transaction that stores it (at consent), so parallel consents see each other.
    """
    protocol = protocol_of(study)
    if not protocol.conditions:
        return None
    rows = dict(session.execute(
        select(models.Participant.condition, func.count()).where(holding_place(study, protocol))
        .group_by(models.Participant.condition)).all())
    counts = [rows.get(c.name, 0) for c in protocol.conditions]
    fewest = [c.name for c, n in zip(protocol.conditions, counts) if n == min(counts)]
    return fewest[rng_bits % len(fewest)]


def finished_trials(session: Session, study: models.Study, *, counting_only: bool = True) -> list[TrialOutcome]:
    """Trials of participants who finished every trial.

    With `counting_only` (the human rows), only complete participants of a study that counts:
    no preview study, no guest, no excluded or withdrawn participant.
    """
    q = (select(models.Episode.participant_id, models.Episode.found, models.Episode.num_targets, models.Episode.step,
                models.Episode.shortest)
         .join(models.Participant, models.Participant.id == models.Episode.participant_id)
         .where(models.Participant.study_id == study.id, models.Participant.trials_done_at.is_not(None),
                models.Episode.kind == models.EpisodeKind.TRIAL))
    if counting_only:
        if not counts_toward_results(study):
            return []
        q = q.where(models.Participant.status == models.Status.COMPLETE)
    return [TrialOutcome(participant=p, success=episode_success(found, n), steps=s, shortest=short)
            for p, found, n, s, short in session.execute(q)]


def set_status(db: Database, session: Session, participant: models.Participant, status: str,
               reason: str | None = None) -> None:
    with db.transaction(session):
        participant.status = status
        participant.status_reason = reason


def restored_status(study: models.Study, participant: models.Participant) -> str:
    """What an excluded participant goes back to."""
    if protocol_of(study).preview or participant.pid.startswith("guest-"):
        return models.Status.PREVIEW
    return models.Status.COMPLETE if participant.completed_at is not None else models.Status.ACTIVE


def delete_participant_data(db: Database, session: Session, participant: models.Participant) -> dict[str, int]:
    """Delete a participant's episodes, steps, replays, events and answers (withdrawal, or a request).

    The participant row stays, stripped to its status and times, so that a reload shows the
    withdrawal code and the place counts stay right.
    """
    ids = list(session.scalars(select(models.Episode.id).where(models.Episode.participant_id == participant.id)))
    with db.transaction(session):
        n_steps = session.execute(delete(models.Step).where(models.Step.episode_id.in_(ids))).rowcount if ids else 0
        n_replays = session.execute(delete(models.Replay).where(models.Replay.episode_id.in_(ids))).rowcount if ids else 0
        n_episodes = session.execute(delete(models.Episode).where(models.Episode.participant_id == participant.id)).rowcount
        n_events = session.execute(delete(models.Event).where(models.Event.participant_id == participant.id)).rowcount
        participant.answers = None
        participant.events = 0
    return {"episodes": n_episodes, "steps": n_steps, "replays": n_replays, "events": n_events}


# quality flags: thresholds a person's play does not reach, but a script's does
FAST_STEP_S = 0.08  # a median step interval below this is faster than people press keys
LONG_BLUR_S = 30.0
ORACLE_RATIO = 1.25  # the first trial, with nothing learnt yet, in at most this times the shortest search


def quality_flags(session: Session, study: models.Study) -> dict[str, list[str]]:
    """Automatic flags for the admin to review, per participant id (none: an empty list)."""
    people = {p.id: p for p in session.scalars(select(models.Participant).where(models.Participant.study_id == study.id))}
    flags: dict[str, list[str]] = {pid: [] for pid in people}
    if not people:
        return flags
    trials = list(session.execute(
        select(models.Episode.id, models.Episode.participant_id, models.Episode.index, models.Episode.terminated,
               models.Episode.step, models.Episode.shortest)
        .where(models.Episode.participant_id.in_(list(people)), models.Episode.kind == models.EpisodeKind.TRIAL)))
    stamps: dict[str, list] = {}
    owner = {eid: who for eid, who, *_ in trials}
    if owner:
        for eid, ts in session.execute(select(models.Step.episode_id, models.Step.server_ts)
                                       .where(models.Step.episode_id.in_(list(owner)))
                                       .order_by(models.Step.episode_id, models.Step.seq)):
            stamps.setdefault(owner[eid], []).append((eid, ts))
    for who, rows in stamps.items():
        gaps = [(b[1] - a[1]).total_seconds() for a, b in zip(rows, rows[1:]) if a[0] == b[0]]
        if len(gaps) >= 10:
            gaps.sort()
            median = gaps[len(gaps) // 2]
            if median < FAST_STEP_S:
                flags[who].append(f"fast steps (median {median * 1000:.0f} ms)")
    for who, p in people.items():
        if p.events == 0 and who in stamps:
            flags[who].append("no browser events")
    for _eid, who, index, terminated, steps, shortest in trials:
        if index == 0 and terminated and steps <= ORACLE_RATIO * shortest:
            flags[who].append(f"oracle-like path on the first trial ({steps} steps, shortest {shortest})")
    blur: dict[str, float] = {}
    open_blur: dict[str, float] = {}
    for who, kind, ts in session.execute(
            select(models.Event.participant_id, models.Event.type, models.Event.client_ts)
            .where(models.Event.participant_id.in_(list(people)), models.Event.type.in_(("blur", "focus")))
            .order_by(models.Event.id)):
        if ts is None:
            continue
        if kind == "blur":
            open_blur.setdefault(who, ts)
        elif who in open_blur:
            blur[who] = max(blur.get(who, 0.0), (ts - open_blur.pop(who)) / 1000)
    for who, longest in blur.items():
        if longest >= LONG_BLUR_S:
            flags[who].append(f"long blur ({longest:.0f} s away)")
    return flags


def human_row(session: Session, study: models.Study) -> dict | None:
    protocol = protocol_of(study)
    return human_summary(protocol.env, finished_trials(session, study), protocol.n_trials)


def export_tables(session: Session, study: models.Study) -> dict[str, list[dict[str, Any]]]:
    """Every row of a study as plain dicts: participants, episodes, steps, events."""
    protocol = protocol_of(study)
    people = list(session.scalars(select(models.Participant).where(models.Participant.study_id == study.id)
                                  .order_by(models.Participant.created_at)))
    ids = [p.id for p in people]
    flags = quality_flags(session, study)
    participants = []
    for p in people:
        order = assign(protocol, p.order_seed, p.trial_levels)
        participants.append({
            "participant_id": p.id, "pid": p.pid, "study": study.slug, "phase": p.phase, "order_seed": p.order_seed,
            "practice_order": order.practice, "trial_order": order.trials, "created_at": p.created_at,
            "consent_at": p.consent_at, "instructions_at": p.instructions_at, "trials_done_at": p.trials_done_at,
            "completed_at": p.completed_at, "completion_code": p.completion_code, "answers": p.answers,
            "status": p.status, "status_reason": p.status_reason, "condition": p.condition,
            # no panel session id: it resumes the participant, and only its hash is stored
            "panel_study": p.panel_study, "panel_assignment": p.panel_assignment, "panel_hit": p.panel_hit,
            "comprehension_attempts": p.comprehension_attempts, "declined_at": p.declined_at,
            "withdrawn_at": p.withdrawn_at, "timed_out_at": p.timed_out_at, "seen_at": p.seen_at,
            "flags": flags.get(p.id, []),
        })
    episodes, steps, events = [], [], []
    if ids:
        eps = list(session.scalars(select(models.Episode).where(models.Episode.participant_id.in_(ids))
                                   .order_by(models.Episode.created_at)))
        for e in eps:
            success = e.success
            episodes.append({
                "episode_id": e.id, "participant_id": e.participant_id, "kind": e.kind, "index": e.index, "env": e.env,
                "grid": [e.grid_h, e.grid_w], "level": e.level, "start": [e.start_row, e.start_col],
                "target_cells": e.target_cells, "steps": e.step, "found": e.found, "num_targets": e.num_targets,
                "success": success, "truncated": e.truncated, "shortest": e.shortest,
                "spl": spl_term(success, e.step, e.shortest) if e.done else None,
                "created_at": e.created_at, "finished_at": e.finished_at, "client": e.client,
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
    db = Database(db_url, read_only=True)  # a reading command: safe beside a running server
    rows = []
    with db.session() as session:
        for study in session.scalars(select(models.Study).order_by(models.Study.slug)):
            row = human_row(session, study)
            if row is not None:
                rows.append({**row, "agent": "human", "study": study.slug})
    db.engine.dispose()
    return rows

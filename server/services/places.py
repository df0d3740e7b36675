"""Places in a study: taken at consent, given back by an idle participant, and one participation per panel id.

A join creates a participant that holds nothing: no place toward `max_participants`, no condition
and no trial levels, so joins that never consent cannot fill a study. Consent takes a place,
assigns the condition and the participant's own trial levels from the study's pool (the least
played first), all in one write transaction: on SQLite that holds the database's writer lock
(`Database.writing`, a file lock that every worker process queues on), and on other backends the
study's row is locked (SELECT ... FOR UPDATE), so parallel consents, from any worker, see each other.

A consented participant who makes no request for the protocol's `place_timeout_min` times out:
its status and phase become `timed_out`, its place goes back, and it is told so when it returns.
Nothing runs on a timer: whoever looks first (the participant's next request, a join, a consent,
the admin's pages) marks it, by the same rule, with a conditional UPDATE.
"""

from __future__ import annotations

import secrets
from collections import Counter
from datetime import timedelta

from sqlalchemy import or_, select, update
from sqlalchemy.orm import Session

from server.core import models
from server.core.db import Database
from server.services.recording import as_utc
from server.services.study_store import CLOCKED, IN_PROGRESS, LEAVERS, idle, join_refusal, pick_condition, protocol_of
from studies.assignment import pool_levels
from studies.protocol import Protocol

TOUCH_S = 60.0  # seen_at is written at most this often per participant (to the minute, not per key press)
ENDED = (models.Phase.COMPLETE, models.Phase.WITHDRAWN, models.Phase.DECLINED, models.Phase.TIMED_OUT)


def timed_out_message(protocol: Protocol) -> str:
    return (f"your session timed out: nothing happened for more than {protocol.place_timeout_min:g} minutes, so "
            "your place in the study was given back; the study has ended for you")


def expire_idle(session: Session, study: models.Study, protocol: Protocol | None = None) -> int:
    """Mark this study's idle participants timed_out; inside a write transaction. Returns how many."""
    protocol = protocol or protocol_of(study)
    now = models.utcnow()
    return session.execute(update(models.Participant).where(idle(study, protocol, now)).values(
        status=models.Status.TIMED_OUT, phase=models.Phase.TIMED_OUT, timed_out_at=now)).rowcount


def time_out_idle(db: Database, session: Session, study: models.Study) -> int:
    """expire_idle in a transaction of its own, and only when someone is idle (no write otherwise)."""
    protocol = protocol_of(study)
    if session.scalar(select(models.Participant.id).where(idle(study, protocol)).limit(1)) is None:
        return 0
    with db.transaction(session):
        return expire_idle(session, study, protocol)


def _lock_study(session: Session, study: models.Study) -> None:
    """Serialise place-taking per study where the backend has row locks (SQLite ignores FOR UPDATE and
    is serialised by the writer lock the transaction already holds)."""
    session.execute(select(models.Study.id).where(models.Study.id == study.id).with_for_update())


def level_plays(session: Session, study: models.Study) -> Counter:
    """How often each pool level is assigned to a participant who counts toward the balance: holding a
    place, and not excluded (a timed-out, withdrawn or excluded participant's levels are played again)."""
    P = models.Participant
    plays: Counter = Counter()
    for levels in session.scalars(select(P.trial_levels).where(
            P.study_id == study.id, P.consent_at.is_not(None), P.trial_levels.is_not(None),
            P.status.not_in((*LEAVERS, models.Status.EXCLUDED)))):
        plays.update(int(v) for v in levels)
    return plays


def take_place(db: Database, session: Session, participant: models.Participant, study: models.Study) -> str | None:
    """Consent: take a place, a condition and the trial levels, atomically. Returns why not (closed or full),
    or None (also when the participant had moved on already: a double click consents once)."""
    protocol = protocol_of(study)
    with db.transaction(session):
        _lock_study(session, study)
        expire_idle(session, study, protocol)
        refusal = join_refusal(session, study)
        if refusal is None:
            levels = None
            if protocol.n_trials < len(protocol.trial_levels):
                levels = pool_levels(protocol.trial_levels, level_plays(session, study), protocol.n_trials)
            now = models.utcnow()
            session.execute(update(models.Participant).where(
                models.Participant.id == participant.id, models.Participant.phase == models.Phase.CONSENT).values(
                phase=models.Phase.INSTRUCTIONS, consent_at=now, seen_at=now, trial_levels=levels,
                condition=pick_condition(session, study, secrets.randbits(16))))
    session.refresh(participant)
    return refusal


def check_in(db: Database, session: Session, participant: models.Participant, study: models.Study | None = None,
             *, place_timeout_min: float | None = None) -> None:
    """A request with the participant's token: activity that keeps its place, unless it has been idle too long,
    in which case it times out first (and `participant.phase` says so). The timeout is the protocol's
    `place_timeout_min`, read from the study row unless the caller has it already."""
    if participant.consent_at is None or participant.phase not in IN_PROGRESS or participant.status not in CLOCKED:
        return
    if place_timeout_min is None:
        study = study or session.get(models.Study, participant.study_id)
        place_timeout_min = study.protocol.get("place_timeout_min")
    timeout_s = 60.0 * float(place_timeout_min or 60.0)
    now = models.utcnow()
    seen = as_utc(participant.seen_at or participant.consent_at)
    away = (now - seen).total_seconds()
    P = models.Participant
    live = (P.id == participant.id, P.status.in_(CLOCKED), P.phase.in_(IN_PROGRESS))
    if away > timeout_s:
        stale = or_(P.seen_at.is_(None), P.seen_at < now - timedelta(seconds=timeout_s))
        with db.transaction(session):
            session.execute(update(P).where(*live, stale).values(
                status=models.Status.TIMED_OUT, phase=models.Phase.TIMED_OUT, timed_out_at=now))
        session.refresh(participant)
    elif away >= min(TOUCH_S, timeout_s / 10):
        with db.transaction(session):
            touched = session.execute(update(P).where(*live).values(seen_at=now)).rowcount
        if touched:
            participant.seen_at = now
        else:  # timed out meanwhile by another request or worker
            session.refresh(participant)


def earlier_participation(session: Session, study: models.Study, pid: str) -> models.Participant | None:
    """A participation of this panel id that is over (complete, withdrawn, declined, timed out), under the pid
    itself or claimed by a later join of it; None if it has none."""
    P = models.Participant
    return session.scalar(select(P).where(P.study_id == study.id, or_(P.pid == pid, P.claimed_pid == pid),
                                          P.phase.in_(ENDED)).order_by(P.created_at).limit(1))


def once_only_message(protocol: Protocol, earlier: models.Participant) -> str:
    if earlier.phase == models.Phase.TIMED_OUT:
        return f"this participant id cannot start the study again: {timed_out_message(protocol)}"
    what = {models.Phase.COMPLETE: "completed it", models.Phase.WITHDRAWN: "withdrew from it",
            models.Phase.DECLINED: "declined to take part"}.get(earlier.phase, "taken part")
    return f"this participant id has already {what}: each person takes part in this study once"

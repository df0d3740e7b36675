"""The participant's session flow: where a participant stands, and how each request moves them on.

The phases run consent → instructions → (comprehension) → (practice) → trials → (questionnaire) →
complete, in `models.Phase`; declined, withdrawn and timed_out end a session early. Every move is
a guarded UPDATE (`advance`): it happens only if the participant is still where the request found
them, so a double click, or the same click on a second worker, moves them once.

Refusals are domain errors (`server.core.errors`): `Conflict` (409) for a request that does not fit
the phase, `Invalid` (422) for answers that do not fit the protocol, `Unauthorized` (401) for a
token nobody holds. The routers (`server.api.routers.session`) only translate HTTP.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sqlalchemy import and_, case, or_, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from server.core import models
from server.core.caches import LRU
from server.core.db import Database
from server.core.errors import Conflict, Invalid, NotFound, RateLimited, Unauthorized
from server.core.live import LiveEpisodes
from server.core.models import EpisodeKind, Phase, Status
from server.schemas import RevealedTrial, SessionEpisode, SessionState, SessionStepPublic
from server.services.episodes import episode_path, start_episode, visited_cells
from server.services.places import check_in, take_place, timed_out_message
from server.services.recording import as_utc
from server.services.steps import truncate_episode
from server.services.study_store import delete_participant_data, protocol_of
from studies.assignment import assign, completion_code, random_code
from studies.protocol import Protocol
from vsearch_core.envs.specs import make_spec

PLAY_PHASES = {Phase.PRACTICE: EpisodeKind.PRACTICE, Phase.TRIALS: EpisodeKind.TRIAL}
PARTICIPANT_KINDS = (EpisodeKind.PRACTICE, EpisodeKind.TRIAL)  # the episodes of a session
ENDED = (Phase.COMPLETE, Phase.DECLINED, Phase.WITHDRAWN)  # the session is over: a code and a link back
CLIENTS = ("page", "viser")  # the front ends: the browser's play page, and `vsearch view --play --study`


# --- where a participant stands ---------------------------------------------------------------

def current_slot(participant: models.Participant) -> tuple[str, int] | None:
    """(episode kind, index) the participant is on, if they are in a playing phase."""
    kind = PLAY_PHASES.get(participant.phase)
    if kind is None:
        return None
    return kind, participant.practice_index if kind == EpisodeKind.PRACTICE else participant.trial_index


def current_episode(session: Session, participant: models.Participant) -> models.Episode | None:
    slot = current_slot(participant)
    if slot is None:
        return None
    return session.scalar(select(models.Episode).where(
        models.Episode.participant_id == participant.id, models.Episode.kind == slot[0], models.Episode.index == slot[1]))


def playing(session: Session, participant: models.Participant) -> models.Episode:
    e = current_episode(session, participant)
    if e is None:
        raise Conflict("no episode is open: POST /api/session/episode first")
    return e


def study_protocol(session: Session, protocols: LRU, study_id: int) -> Protocol:
    """A study's protocol, parsed once per app: a study's protocol never changes after it is created,
    and studies are never deleted, so its id names it for good."""
    return protocols.get(study_id, lambda: protocol_of(session.get(models.Study, study_id)))


def protocol_for(session: Session, protocols: LRU, participant: models.Participant) -> Protocol:
    return study_protocol(session, protocols, participant.study_id)


def check_playing(protocol: Protocol, participant: models.Participant) -> None:
    """Conflict for a session that timed out, saying so."""
    if participant.phase == Phase.TIMED_OUT:
        raise Conflict(timed_out_message(protocol))


def check_client(protocol: Protocol, client: str) -> None:
    """Conflict for a front end the protocol's `client` does not allow, saying which one does."""
    if protocol.allows(client):
        return
    if client == "viser":
        raise Conflict(f"study {protocol.slug!r} is played on the browser's play page (/play/{protocol.slug}), "
                       "not in the viser viewer")
    raise Conflict(f"study {protocol.slug!r} is played in the 3D viewer, not on this page: "
                   f"vsearch view --play --study {protocol.slug} --pid <your id> --server <this server>")


def record_client(db: Database, session: Session, e: models.Episode, client: str) -> None:
    """Add `client` to the front ends that opened the episode (a resume in the other client adds it)."""
    clients = [c for c in (e.client or "").split(",") if c]
    if client in clients:
        return
    with db.transaction(session):
        e.client = ",".join(sorted({*clients, client}))


def visited_aid(protocol: Protocol, participant: models.Participant) -> bool:
    return protocol.condition(participant.condition).visited_aid


def time_left(e, protocol: Protocol) -> float | None:
    """Seconds left on a trial with a time limit (counted from when the episode was first shown)."""
    if e.kind != EpisodeKind.TRIAL or not protocol.time_limit_s:
        return None
    used = (models.utcnow() - as_utc(e.created_at)).total_seconds()
    return max(0.0, protocol.time_limit_s - used)


def shows_targets(protocol: Protocol, kind: str) -> bool:
    """Whether an episode's targets are shown once it is over: always after practice; after a trial only
    with `reveal = "trial"` (with "end", all of them on completion; with "never", not at all)."""
    return kind != EpisodeKind.TRIAL or protocol.reveal == "trial"


# --- what a participant is shown --------------------------------------------------------------

def episode_view(session: Session, e: models.Episode, protocol: Protocol, aid: bool) -> SessionEpisode:
    done = e.done
    left = None if done else time_left(e, protocol)
    return SessionEpisode(
        episode_id=e.id, kind=e.kind, index=e.index, grid=[e.grid_h, e.grid_w], position=[e.row, e.col], step=e.step,
        found=e.found, targets=e.num_targets, done=done, terminated=e.terminated, truncated=e.truncated,
        success=e.success if done else None, visited=visited_cells(session, e) if aid else None,
        target_cells=e.target_cells if done and shows_targets(protocol, e.kind) else None,
        step_limit=e.max_steps, time_left_s=None if left is None else round(left, 3),
        path=episode_path(session, e),
    )


def session_state(session: Session, participant: models.Participant, protocol: Protocol, **extra: Any) -> SessionState:
    e = current_episode(session, participant)
    aid = visited_aid(protocol, participant)
    out = SessionState(
        phase=participant.phase, practice_index=participant.practice_index, n_practice=len(protocol.practice_levels),
        trial_index=participant.trial_index, n_trials=protocol.n_trials,
        episode=episode_view(session, e, protocol, aid) if e is not None else None, visited_aid=aid,
        comprehension_attempts=participant.comprehension_attempts, **extra,
    )
    if participant.phase in ENDED:
        out.completion_code = participant.completion_code
        # a withdrawal goes back to the panel as a decline does, unless the protocol has a link of its own for it
        url = {Phase.COMPLETE: protocol.redirect_url, Phase.DECLINED: protocol.decline_redirect_url,
               Phase.WITHDRAWN: protocol.withdraw_redirect_url or protocol.decline_redirect_url}.get(participant.phase)
        out.redirect_url = url.replace("{code}", participant.completion_code or "") if url else None
    if participant.phase == Phase.COMPLETE:
        study = session.get(models.Study, participant.study_id)
        q = select(models.Episode.replay_id).where(models.Episode.participant_id == participant.id,
                                                   models.Episode.replay_id.is_not(None))
        if not study.published:  # trial levels stay private: practice replays only
            q = q.where(models.Episode.kind == EpisodeKind.PRACTICE)
        out.replays = list(session.scalars(q.order_by(models.Episode.kind, models.Episode.index)))
        if protocol.reveal == "end":
            out.revealed = [RevealedTrial(index=e.index, steps=e.step, found=e.found, targets=e.num_targets,
                                          success=e.success, target_cells=e.target_cells)
                            for e in _trials(session, participant) if e.done]
    return out


def _trials(session: Session, participant: models.Participant):
    return session.scalars(select(models.Episode).where(
        models.Episode.participant_id == participant.id, models.Episode.kind == EpisodeKind.TRIAL)
        .order_by(models.Episode.index))


def finished_scene_replay(session: Session, participant: models.Participant, protocol: Protocol) -> models.Replay:
    """The current episode's replay, for its feedback scene: only once it is over, and where targets are shown."""
    e = playing(session, participant)
    if not e.done or e.replay_id is None:
        raise Conflict("the full scene is shown only once the episode is over")
    if not shows_targets(protocol, e.kind):
        raise Conflict("this study does not show a search's targets after it")
    return session.get(models.Replay, e.replay_id)


def revealed_trial_replay(session: Session, participant: models.Participant, protocol: Protocol,
                          index: int) -> models.Replay:
    """A finished trial's replay: only once the session is complete, and where `reveal` is "end" or "trial"."""
    if protocol.reveal == "never":
        raise Conflict("this study does not show the searches' targets")
    if participant.phase != Phase.COMPLETE:
        raise Conflict("the searches' targets are shown once the study is complete")
    e = session.scalar(select(models.Episode).where(models.Episode.participant_id == participant.id,
                                                    models.Episode.kind == EpisodeKind.TRIAL,
                                                    models.Episode.index == index))
    if e is None or e.replay_id is None:
        raise NotFound(f"no finished trial {index}")
    return session.get(models.Replay, e.replay_id)


# --- moving on ---------------------------------------------------------------------------------

def advance(db: Database, session: Session, participant: models.Participant, expect: dict[str, Any], **values: Any) -> bool:
    """Move the participant on only if they are still where `expect` says (double clicks move once)."""
    stmt = update(models.Participant).where(models.Participant.id == participant.id)
    for key, value in expect.items():
        stmt = stmt.where(getattr(models.Participant, key) == value)
    with db.transaction(session):
        moved = session.execute(stmt.values(**values)).rowcount == 1
    session.refresh(participant)
    return moved


def completed(protocol: Protocol) -> dict[str, Any]:
    """The values that complete a session (a preview participant stays a preview)."""
    return {"completed_at": models.utcnow(), "completion_code": completion_code(protocol),
            "status": case((models.Participant.status == Status.ACTIVE, Status.COMPLETE.value),
                           else_=models.Participant.status)}


def after_trials(protocol: Protocol) -> dict[str, Any]:
    now = models.utcnow()
    if protocol.questionnaire:
        return {"phase": Phase.QUESTIONNAIRE, "trials_done_at": now}
    return {"phase": Phase.COMPLETE, "trials_done_at": now, **completed(protocol)}


def first_play_phase(protocol: Protocol) -> Phase:
    return Phase.PRACTICE if protocol.practice_levels else Phase.TRIALS


def consent(db: Database, session: Session, participant: models.Participant, protocol: Protocol, client: str) -> None:
    """Take a place, a condition and trial levels (server.services.places); a front end the protocol's
    `client` does not allow is refused first, before a place is taken."""
    if participant.phase != Phase.CONSENT:
        return
    check_client(protocol, client)
    refusal = take_place(db, session, participant, session.get(models.Study, participant.study_id))
    if refusal is not None:
        raise Conflict(refusal + "; thank you for your interest")


def decline(db: Database, session: Session, participant: models.Participant, protocol: Protocol) -> None:
    if participant.phase == Phase.CONSENT:
        advance(db, session, participant, {"phase": Phase.CONSENT}, phase=Phase.DECLINED, status=Status.DECLINED,
                declined_at=models.utcnow(), completion_code=protocol.decline_code or random_code())
    elif participant.phase != Phase.DECLINED:
        raise Conflict(f"consent was already given (phase {participant.phase!r}); withdraw instead")


def withdraw(db: Database, session: Session, participant: models.Participant, protocol: Protocol) -> None:
    """The protocol's `withdraw` says whether the data are deleted or kept, marked."""
    if participant.phase in (Phase.COMPLETE, Phase.DECLINED):
        raise Conflict(f"the session is over (phase {participant.phase!r}); ask the researcher to delete your data")
    if participant.phase == Phase.WITHDRAWN:
        return
    moved = advance(db, session, participant, {"phase": participant.phase}, phase=Phase.WITHDRAWN,
                    status=Status.WITHDRAWN, withdrawn_at=models.utcnow(),
                    completion_code=protocol.withdraw_code or random_code())
    if moved and protocol.withdraw == "delete":
        delete_participant_data(db, session, participant)


def instructions_done(db: Database, session: Session, participant: models.Participant, protocol: Protocol) -> None:
    if participant.phase == Phase.CONSENT:
        raise Conflict("give consent first (POST /api/session/consent)")
    if participant.phase == Phase.INSTRUCTIONS:
        after = Phase.COMPREHENSION if protocol.comprehension else first_play_phase(protocol)
        advance(db, session, participant, {"phase": Phase.INSTRUCTIONS}, phase=after, instructions_at=models.utcnow())


def comprehension(db: Database, session: Session, participant: models.Participant, protocol: Protocol,
                  answers: dict[str, Any]) -> list[str] | None:
    """Check the answers on the instructions: all right goes on to play, any wrong one back to the
    instructions. The wrong items in the protocol's order, or None if the participant is not at the check."""
    if participant.phase != Phase.COMPREHENSION:
        if participant.phase in (Phase.CONSENT, Phase.INSTRUCTIONS):
            raise Conflict(f"the check follows the instructions; the session is in phase {participant.phase!r}")
        return None
    items = {c.id: c for c in protocol.comprehension}
    unknown = sorted(set(answers) - set(items))
    if unknown:
        raise Invalid(f"unknown comprehension items: {', '.join(unknown)}")
    missing = sorted(set(items) - set(answers))
    if missing:
        raise Invalid(f"answer every item; missing: {', '.join(missing)}")
    wrong = [i for i, c in items.items() if answers[i] != c.answer]
    attempts = participant.comprehension_attempts + 1
    advance(db, session, participant, {"phase": Phase.COMPREHENSION, "comprehension_attempts": attempts - 1},
            phase=Phase.INSTRUCTIONS if wrong else first_play_phase(protocol), comprehension_attempts=attempts)
    return wrong


def open_episode(db: Database, session: Session, lives: LiveEpisodes, participant: models.Participant,
                 protocol: Protocol, client: str) -> SessionEpisode:
    """The current practice or trial episode: created on the first call, the same one after a reload; it
    records the front ends that opened it."""
    slot = current_slot(participant)
    if slot is None:
        raise Conflict(f"no episode to play in phase {participant.phase!r}")
    check_client(protocol, client)
    aid = visited_aid(protocol, participant)
    existing = current_episode(session, participant)
    if existing is not None:
        record_client(db, session, existing, client)
        return episode_view(session, existing, protocol, aid)
    kind, index = slot
    order = assign(protocol, participant.order_seed, participant.trial_levels)
    levels = order.practice if kind == EpisodeKind.PRACTICE else order.trials
    if index >= len(levels):  # a participant who consented without levels (it cannot happen since pools)
        raise Conflict(f"no {kind} level is assigned to this participant; ask the researcher to reset it")
    episode, engine = start_episode(make_spec(protocol.env, protocol.grid), levels[index], kind=kind,
                                    participant_id=participant.id, index=index,
                                    max_steps=protocol.step_limit if kind == EpisodeKind.TRIAL else None)
    episode.client = client
    try:
        with db.transaction(session):
            session.add(episode)
        lives.put(episode.id, engine)
    except IntegrityError:  # a parallel call created it first
        session.rollback()
        episode = current_episode(session, participant)
        record_client(db, session, episode, client)
    return episode_view(session, episode, protocol, aid)


def expire(db: Database, session: Session, lives: LiveEpisodes, participant: models.Participant,
           protocol: Protocol) -> SessionEpisode:
    """End the current trial when its time limit has run out (the page calls this when its countdown ends)."""
    e = playing(session, participant)
    left = time_left(e, protocol)
    if left is None:
        raise Conflict("this search has no time limit")
    if not e.done:
        if left > 0.5:  # the page's clock may run a little ahead of the server's
            raise Conflict(f"{left:.1f} s are left in this search")
        truncate_episode(db, session, lives, e.id)
        e = current_episode(session, participant)
    return episode_view(session, e, protocol, visited_aid(protocol, participant))


def next_episode(db: Database, session: Session, participant: models.Participant, protocol: Protocol) -> None:
    """Move on to the next practice or trial episode; only once the current one is over."""
    if not playing(session, participant).done:
        raise Conflict("the current episode is not over yet")
    if participant.phase == Phase.PRACTICE:
        i = participant.practice_index + 1
        where = {"phase": Phase.PRACTICE, "practice_index": i - 1}
        if i < len(protocol.practice_levels):
            advance(db, session, participant, where, practice_index=i)
        else:
            advance(db, session, participant, where, phase=Phase.TRIALS)
    else:
        i = participant.trial_index + 1
        where = {"phase": Phase.TRIALS, "trial_index": i - 1}
        if i < protocol.n_trials:
            advance(db, session, participant, where, trial_index=i)
        else:
            advance(db, session, participant, where, **after_trials(protocol))


def store_events(db: Database, session: Session, participant: models.Participant, events, cap: int) -> int:
    """Browser events, stored with the current episode: only after consent and not after a withdrawal,
    at most `cap` per participant (RateLimited beyond). Returns how many were stored."""
    if participant.consent_at is None or participant.phase in (Phase.CONSENT, Phase.DECLINED):
        raise Conflict("nothing is recorded before consent: give consent first (POST /api/session/consent)")
    if participant.phase == Phase.WITHDRAWN:
        raise Conflict("the participant has withdrawn: nothing more is recorded")
    e = current_episode(session, participant)
    now = models.utcnow()
    rows = [models.Event(participant_id=participant.id, episode_id=e.id if e else None, type=ev.type,
                         client_ts=ev.client_ts, server_ts=now, detail=ev.detail) for ev in events]
    if not rows:
        return 0
    with db.writing():
        # count and store in one transaction: the conditional UPDATE keeps the cap across worker processes
        counted = session.execute(
            update(models.Participant)
            .where(models.Participant.id == participant.id, models.Participant.events + len(rows) <= cap)
            .values(events=models.Participant.events + len(rows))).rowcount == 1
        if not counted:
            session.rollback()
        else:
            session.add_all(rows)
            session.commit()
    if not counted:
        raise RateLimited(f"this participant has stored the most events allowed ({cap}); no more are kept", None)
    return len(rows)


def check_answers(protocol: Protocol, answers: dict[str, Any]) -> None:
    questions = {q.id: q for q in protocol.questionnaire}
    unknown = sorted(set(answers) - set(questions))
    if unknown:
        raise Invalid(f"unknown questionnaire items: {', '.join(unknown)}")
    for q in protocol.questionnaire:
        value = answers.get(q.id)
        if value is None or value == "":
            if q.required:
                raise Invalid(f"questionnaire item {q.id!r} is required")
            continue
        if q.kind == "text":
            if not isinstance(value, str):
                raise Invalid(f"questionnaire item {q.id!r} takes text")
        elif isinstance(value, bool) or not (
            value in q.options or (q.kind == "likert" and isinstance(value, int) and 1 <= value <= len(q.options))
        ):
            raise Invalid(f"questionnaire item {q.id!r} must be one of: {', '.join(q.options)}")


def submit_questionnaire(db: Database, session: Session, participant: models.Participant, protocol: Protocol,
                         answers: dict[str, Any]) -> None:
    """Store the answers; the session completes and carries the completion code."""
    if participant.phase == Phase.COMPLETE:
        return
    if participant.phase != Phase.QUESTIONNAIRE:
        raise Conflict(f"the questionnaire comes after the trials; the session is in phase {participant.phase!r}")
    check_answers(protocol, answers)
    advance(db, session, participant, {"phase": Phase.QUESTIONNAIRE}, phase=Phase.COMPLETE, answers=answers,
            **completed(protocol))


# --- the key press -----------------------------------------------------------------------------

_P, _E = models.Participant, models.Episode
# the participant and their current episode in one SELECT: the key press's only read
_PARTICIPANT_AND_EPISODE = (
    select(_P, _E).outerjoin(_E, and_(_E.participant_id == _P.id, or_(
        and_(_P.phase == Phase.PRACTICE, _E.kind == EpisodeKind.PRACTICE, _E.index == _P.practice_index),
        and_(_P.phase == Phase.TRIALS, _E.kind == EpisodeKind.TRIAL, _E.index == _P.trial_index)))))


NO_TOKEN = "participant token required: send the X-Participant-Token header from join"
UNKNOWN_TOKEN = "unknown participant token; join the study again with your participant id"


def participant_of(session: Session, token: str | None) -> models.Participant:
    """The participant whose token this is; Unauthorized without a token or for an unknown one."""
    if not token:
        raise Unauthorized(NO_TOKEN)
    participant = session.scalar(select(models.Participant).where(models.Participant.token == token))
    if participant is None:
        raise Unauthorized(UNKNOWN_TOKEN)
    return participant


def episode_to_step(db: Database, session: Session, lives: LiveEpisodes, protocols: LRU,
                    token: str | None) -> tuple[models.Episode, bool]:
    """The token's current episode, and whether its targets are shown at its end.

    One SELECT reads the participant and their episode, and the protocol comes from the app's cache;
    the request counts as activity (a write at most once a minute, `check_in`). Past a trial's time
    limit the trial is ended instead (Conflict), and a session that timed out is refused."""
    if not token:
        raise Unauthorized(NO_TOKEN)
    row = session.execute(_PARTICIPANT_AND_EPISODE.where(_P.token == token)).first()
    if row is None:
        raise Unauthorized(UNKNOWN_TOKEN)
    participant, e = row
    protocol = protocol_for(session, protocols, participant)
    check_in(db, session, participant, place_timeout_min=protocol.place_timeout_min)
    check_playing(protocol, participant)
    if e is None or current_slot(participant) is None:
        raise Conflict("no episode is open: POST /api/session/episode first")
    if not e.done and time_left(e, protocol) == 0.0:
        truncate_episode(db, session, lives, e.id)
        raise Conflict("the time for this search is up; the search has ended")
    return e, shows_targets(protocol, e.kind)


def step_answer(episode, s, reveal: bool, view_png_b64: str) -> SessionStepPublic:
    done = s.terminated or s.truncated
    return SessionStepPublic(seq=s.seq, position=[s.row, s.col], found=s.found, step=s.seq, terminated=s.terminated,
                             truncated=s.truncated, done=done, success=episode.success if done else None,
                             target_cells=episode.target_cells if done and reveal else None,
                             view="data:image/png;base64," + view_png_b64)


def cell_view(lives: LiveEpisodes, episode, row: int, col: int) -> np.ndarray | None:
    """The view of a cell from the episode's cached engine, without the database; None if no engine is cached
    (or its lock is busy), and the caller draws it the careful way (`server.core.live.view_at`)."""
    return lives.cached_view(episode.id, episode.level, row, col)

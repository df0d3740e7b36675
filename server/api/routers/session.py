"""The participant's session: consent, instructions, practice, trials, questionnaire, completion.

Every response here is built from participant-safe shapes: no level, and target
cells only for an episode that is over. All calls need the participant's token.
"""

from __future__ import annotations

import base64
from typing import Annotated, Any

from fastapi import APIRouter, Depends, HTTPException, Path, Request, Response
from sqlalchemy import case, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from server.api.deps import (
    PARTICIPANT_TOKEN_MAX,
    CachesDep,
    DbDep,
    LivesDep,
    ParticipantDep,
    ParticipantImgDep,
    ParticipantToken,
    SessionDep,
    SettingsDep,
    participant_of,
)
from server.api.hotpath import json_answer, openapi_body, read_json
from server.core import models
from server.core.db import Database
from server.core.errors import RateLimited
from server.core.live import current_view, view_at
from server.schemas import (
    ComprehensionCreate,
    EventsCreate,
    EventsStored,
    QuestionnaireCreate,
    RevealedTrial,
    SessionEpisode,
    SessionState,
    SessionStepCreate,
    SessionStepPublic,
)
from server.services.episodes import episode_path, start_episode, visited_cells
from server.services.places import check_in, take_place, timed_out_message
from server.services.recording import as_utc
from server.services.scenes import scene_png
from server.services.sessions import current_episode, current_slot
from server.services.steps import step_async, truncate_episode
from server.services.study_store import delete_participant_data, protocol_of
from studies.assignment import assign, completion_code, random_code
from studies.protocol import Protocol
from vsearch_core.envs.specs import make_spec
from vsearch_core.viz import encode_png

router = APIRouter(prefix="/session", tags=["session"])


def _protocol(session: Session, participant: models.Participant) -> Protocol:
    return protocol_of(session.get(models.Study, participant.study_id))


CLIENT_HEADER = "x-vsearch-client"  # the 3D viewer sends "viser"; the play page sends nothing


def client_of(request: Request) -> str:
    """The front end a request came from: "viser" (vsearch view --play --study) or "page"."""
    return "viser" if request.headers.get(CLIENT_HEADER, "").strip().lower() == "viser" else "page"


def check_client(protocol: Protocol, client: str) -> None:
    """409 for a front end the protocol's `client` does not allow, saying which one does."""
    if protocol.allows(client):
        return
    if client == "viser":
        raise HTTPException(409, f"study {protocol.slug!r} is played on the browser's play page (/play/{protocol.slug}), "
                                 "not in the viser viewer")
    raise HTTPException(409, f"study {protocol.slug!r} is played in the 3D viewer, not on this page: "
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


def time_left(e: models.Episode, protocol: Protocol) -> float | None:
    """Seconds left on a trial with a time limit (counted from when the episode was first shown)."""
    if e.kind != "trial" or not protocol.time_limit_s:
        return None
    used = (models.utcnow() - as_utc(e.created_at)).total_seconds()
    return max(0.0, protocol.time_limit_s - used)


def shows_targets(protocol: Protocol, kind: str) -> bool:
    """Whether an episode's targets are shown once it is over: always after practice; after a trial only
    with `reveal = "trial"` (with "end", all of them on completion; with "never", not at all)."""
    return kind != "trial" or protocol.reveal == "trial"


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


def state(session: Session, participant: models.Participant, protocol: Protocol | None = None, **extra: Any) -> SessionState:
    protocol = protocol or _protocol(session, participant)
    e = current_episode(session, participant)
    aid = visited_aid(protocol, participant)
    out = SessionState(
        phase=participant.phase, practice_index=participant.practice_index, n_practice=len(protocol.practice_levels),
        trial_index=participant.trial_index, n_trials=protocol.n_trials,
        episode=episode_view(session, e, protocol, aid) if e is not None else None, visited_aid=aid,
        comprehension_attempts=participant.comprehension_attempts, **extra,
    )
    if participant.phase in ("complete", "declined", "withdrawn"):
        out.completion_code = participant.completion_code
        # a withdrawal goes back to the panel as a decline does, unless the protocol has a link of its own for it
        url = {"complete": protocol.redirect_url, "declined": protocol.decline_redirect_url,
               "withdrawn": protocol.withdraw_redirect_url or protocol.decline_redirect_url}.get(participant.phase)
        out.redirect_url = url.replace("{code}", participant.completion_code or "") if url else None
    if participant.phase == "complete":
        study = session.get(models.Study, participant.study_id)
        q = select(models.Episode.replay_id).where(models.Episode.participant_id == participant.id,
                                                   models.Episode.replay_id.is_not(None))
        if not study.published:  # trial levels stay private: practice replays only
            q = q.where(models.Episode.kind == "practice")
        out.replays = list(session.scalars(q.order_by(models.Episode.kind, models.Episode.index)))
        if protocol.reveal == "end":
            out.revealed = [RevealedTrial(index=e.index, steps=e.step, found=e.found, targets=e.num_targets,
                                          success=e.success, target_cells=e.target_cells)
                            for e in session.scalars(select(models.Episode).where(
                                models.Episode.participant_id == participant.id, models.Episode.kind == "trial")
                                .order_by(models.Episode.index)) if e.done]
    return out


def advance(db: Database, session: Session, participant: models.Participant, expect: dict[str, Any], **values: Any) -> bool:
    """Move the participant on only if they are still where `expect` says (double clicks move once)."""
    stmt = update(models.Participant).where(models.Participant.id == participant.id)
    for key, value in expect.items():
        stmt = stmt.where(getattr(models.Participant, key) == value)
    with db.transaction(session):
        moved = session.execute(stmt.values(**values)).rowcount == 1
    session.refresh(participant)
    return moved


def after_trials(protocol: Protocol) -> dict[str, Any]:
    now = models.utcnow()
    if protocol.questionnaire:
        return {"phase": "questionnaire", "trials_done_at": now}
    return {"phase": "complete", "trials_done_at": now, **completed(protocol)}


def completed(protocol: Protocol) -> dict[str, Any]:
    """The values that complete a session (a preview participant stays a preview)."""
    return {"completed_at": models.utcnow(), "completion_code": completion_code(protocol),
            "status": case((models.Participant.status == models.Status.ACTIVE, models.Status.COMPLETE.value),
                          else_=models.Participant.status)}


def playing_participant(participant: ParticipantDep, session: SessionDep) -> models.Participant:
    """The participant, unless its session timed out (409, saying so)."""
    if participant.phase == models.Phase.TIMED_OUT:
        raise HTTPException(409, timed_out_message(_protocol(session, participant)))
    return participant


def playing_participant_img(participant: ParticipantImgDep, session: SessionDep) -> models.Participant:
    return playing_participant(participant, session)


PlayingDep = Annotated[models.Participant, Depends(playing_participant)]
PlayingImgDep = Annotated[models.Participant, Depends(playing_participant_img)]


@router.get("", response_model=SessionState)
def get_state(participant: ParticipantDep, session: SessionDep) -> SessionState:
    """Where the participant is: reloading the page resumes from this."""
    return state(session, participant)


@router.post("/consent", response_model=SessionState,
             responses={409: {"description": "the study filled up or closed before this consent"}})
def consent(request: Request, participant: ParticipantDep, db: DbDep, session: SessionDep) -> SessionState:
    """Consent: the participant takes a place, its condition and its trial levels (server/services/places.py).

    A front end the protocol's `client` does not allow is refused here (409), before a place is taken."""
    if participant.phase == "consent":
        check_client(_protocol(session, participant), client_of(request))
        refusal = take_place(db, session, participant, session.get(models.Study, participant.study_id))
        if refusal is not None:
            raise HTTPException(409, refusal + "; thank you for your interest")
    return state(session, participant)


@router.post("/decline", response_model=SessionState)
def decline(participant: ParticipantDep, db: DbDep, session: SessionDep) -> SessionState:
    """Decline consent: the session ends with the protocol's no-consent code (and redirect)."""
    protocol = _protocol(session, participant)
    if participant.phase == "consent":
        advance(db, session, participant, {"phase": "consent"}, phase="declined", status=models.Status.DECLINED,
                declined_at=models.utcnow(), completion_code=protocol.decline_code or random_code())
    elif participant.phase != "declined":
        raise HTTPException(409, f"consent was already given (phase {participant.phase!r}); withdraw instead")
    return state(session, participant, protocol)


@router.post("/withdraw", response_model=SessionState)
def withdraw(participant: ParticipantDep, db: DbDep, session: SessionDep) -> SessionState:
    """Withdraw at any point before the end: the protocol says whether the data are deleted or kept marked."""
    protocol = _protocol(session, participant)
    if participant.phase in ("complete", "declined"):
        raise HTTPException(409, f"the session is over (phase {participant.phase!r}); ask the researcher to delete "
                                 "your data")
    if participant.phase != "withdrawn":
        moved = advance(db, session, participant, {"phase": participant.phase}, phase="withdrawn", status=models.Status.WITHDRAWN,
                        withdrawn_at=models.utcnow(),
                        completion_code=protocol.withdraw_code or random_code())
        if moved and protocol.withdraw == "delete":
            delete_participant_data(db, session, participant)
    return state(session, participant, protocol)


@router.post("/instructions", response_model=SessionState)
def instructions_done(participant: PlayingDep, db: DbDep, session: SessionDep) -> SessionState:
    protocol = _protocol(session, participant)
    if participant.phase == "consent":
        raise HTTPException(409, "give consent first (POST /api/session/consent)")
    if participant.phase == "instructions":
        if protocol.comprehension:
            advance(db, session, participant, {"phase": "instructions"}, phase="comprehension",
                    instructions_at=models.utcnow())
        else:
            advance(db, session, participant, {"phase": "instructions"}, phase=first_play_phase(protocol),
                    instructions_at=models.utcnow())
    return state(session, participant, protocol)


def first_play_phase(protocol: Protocol) -> str:
    return "practice" if protocol.practice_levels else "trials"


@router.post("/comprehension", response_model=SessionState)
def comprehension(body: ComprehensionCreate, participant: PlayingDep, db: DbDep, session: SessionDep) -> SessionState:
    """Answer the check on the instructions: all right goes on to play, any wrong answer back to the instructions."""
    protocol = _protocol(session, participant)
    if participant.phase != "comprehension":
        if participant.phase in ("consent", "instructions"):
            raise HTTPException(409, f"the check follows the instructions; the session is in phase {participant.phase!r}")
        return state(session, participant, protocol)
    items = {c.id: c for c in protocol.comprehension}
    unknown = sorted(set(body.answers) - set(items))
    if unknown:
        raise HTTPException(422, f"unknown comprehension items: {', '.join(unknown)}")
    missing = sorted(set(items) - set(body.answers))
    if missing:
        raise HTTPException(422, f"answer every item; missing: {', '.join(missing)}")
    wrong = [i for i, c in items.items() if body.answers[i] != c.answer]  # in the protocol's order
    right = not wrong
    attempts = participant.comprehension_attempts + 1
    phase = first_play_phase(protocol) if right else "instructions"
    advance(db, session, participant, {"phase": "comprehension", "comprehension_attempts": attempts - 1},
            phase=phase, comprehension_attempts=attempts)
    return state(session, participant, protocol, comprehension_failed=not right, comprehension_wrong=wrong)


@router.post("/episode", response_model=SessionEpisode)
def open_episode(request: Request, participant: PlayingDep, db: DbDep, session: SessionDep,
                 lives: LivesDep) -> SessionEpisode:
    """The current practice or trial episode: created on the first call, the same one after a reload.

    The episode records the front end that opened it (`client`: page or viser); one the protocol does not
    allow is 409."""
    protocol = _protocol(session, participant)
    slot = current_slot(participant)
    if slot is None:
        raise HTTPException(409, f"no episode to play in phase {participant.phase!r}")
    client = client_of(request)
    check_client(protocol, client)
    aid = visited_aid(protocol, participant)
    existing = current_episode(session, participant)
    if existing is not None:
        record_client(db, session, existing, client)
        return episode_view(session, existing, protocol, aid)
    kind, index = slot
    order = assign(protocol, participant.order_seed, participant.trial_levels)
    levels = order.practice if kind == "practice" else order.trials
    if index >= len(levels):  # a participant who consented without levels (it cannot happen since pools)
        raise HTTPException(409, f"no {kind} level is assigned to this participant; ask the researcher to reset it")
    level = levels[index]
    episode, engine = start_episode(make_spec(protocol.env, protocol.grid), level, kind=kind,
                                    participant_id=participant.id, index=index,
                                    max_steps=protocol.step_limit if kind == "trial" else None)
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


def _playing(session: Session, participant: models.Participant) -> models.Episode:
    e = current_episode(session, participant)
    if e is None:
        raise HTTPException(409, "no episode is open: POST /api/session/episode first")
    return e


@router.get("/episode/view.png", response_class=Response,
            responses={200: {"content": {"image/png": {}}, "description": "a PNG image"}})
def view(participant: PlayingImgDep, session: SessionDep, lives: LivesDep) -> Response:
    """The current 64×64 view (add `&seq=n` to bust caches)."""
    e = _playing(session, participant)
    return Response(encode_png(current_view(session, lives, e)), media_type="image/png",
                    headers={"Cache-Control": "no-store"})


@router.get("/episode/scene.png", response_class=Response,
            responses={200: {"content": {"image/png": {}}, "description": "a PNG image"}})
def scene(participant: PlayingImgDep, session: SessionDep, caches: CachesDep) -> Response:
    """Feedback once the current episode is over: the full scene with the path and the targets (after a
    trial only where the protocol has `reveal = "trial"`)."""
    e = _playing(session, participant)
    if not e.done or e.replay_id is None:
        raise HTTPException(409, "the full scene is shown only once the episode is over")
    if not shows_targets(_protocol(session, participant), e.kind):
        raise HTTPException(409, "this study does not show a search's targets after it")
    return Response(scene_png(caches, session.get(models.Replay, e.replay_id)), media_type="image/png",
                    headers={"Cache-Control": "no-store"})


@router.get("/trials/{index}/scene.png", response_class=Response,
            responses={200: {"content": {"image/png": {}}, "description": "a PNG image"}})
def revealed_scene(index: Annotated[int, Path(ge=0, le=10_000)], participant: PlayingImgDep, session: SessionDep,
                   caches: CachesDep) -> Response:
    """A finished trial's scene with the path and the targets: only once the session is complete, and only
    where the protocol has `reveal = "end"` (or "trial")."""
    protocol = _protocol(session, participant)
    if protocol.reveal == "never" or participant.phase != "complete":
        raise HTTPException(409, "this study does not show the searches' targets" if protocol.reveal == "never"
                            else "the searches' targets are shown once the study is complete")
    e = session.scalar(select(models.Episode).where(models.Episode.participant_id == participant.id,
                                                    models.Episode.kind == "trial", models.Episode.index == index))
    if e is None or e.replay_id is None:
        raise HTTPException(404, f"no finished trial {index}")
    return Response(scene_png(caches, session.get(models.Replay, e.replay_id)), media_type="image/png",
                    headers={"Cache-Control": "no-store"})


@router.post("/steps", response_model=SessionStepPublic, openapi_extra=openapi_body(SessionStepCreate))
async def step(request: Request, x_participant_token: ParticipantToken = None) -> Response:
    """One key press as one step, idempotent by seq like /api/episodes/{id}/steps.

    Past a trial's time limit the trial is ended instead (409: fetch the session again)."""
    body = await read_json(request, SessionStepCreate)
    state = request.app.state
    e, reveal = await state.db.run(lambda session: _episode_to_step(state.db, session, state.lives, x_participant_token))
    episode, s = await step_async(state.db, state.commits, state.lives, e.id, body.seq, body.action, body.client_ts,
                                  kinds=("practice", "trial"))
    return json_answer(await state.db.run(lambda session: _step_answer(session, state.lives, episode, s, reveal)))


async def step_direct(request: Request) -> Response | None:
    """`step` on the direct path (`server.api.hotpath.DirectRoutes`); a token FastAPI would refuse is left to it."""
    token = request.headers.get("x-participant-token")
    if token is not None and len(token) > PARTICIPANT_TOKEN_MAX:
        return None
    return await step(request, token)


def _episode_to_step(db: Database, session: Session, lives, token: str | None) -> tuple[models.Episode, bool]:
    """The participant's current episode, and whether its targets are shown at its end; past a trial's time
    limit it is ended instead (409), and so is a session that timed out."""
    participant = participant_of(session, token)
    study = session.get(models.Study, participant.study_id)
    check_in(db, session, participant, study)
    protocol = protocol_of(study)
    if participant.phase == models.Phase.TIMED_OUT:
        raise HTTPException(409, timed_out_message(protocol))
    e = _playing(session, participant)
    if not e.done and time_left(e, protocol) == 0.0:
        truncate_episode(db, session, lives, e.id)
        raise HTTPException(409, "the time for this search is up; the search has ended")
    return e, shows_targets(protocol, e.kind)


def _step_answer(session: Session, lives, episode, s, reveal: bool) -> SessionStepPublic:
    done = s.terminated or s.truncated
    view = "data:image/png;base64," + base64.b64encode(encode_png(view_at(session, lives, episode, s.row, s.col))).decode()
    return SessionStepPublic(seq=s.seq, position=[s.row, s.col], found=s.found, step=s.seq, terminated=s.terminated,
                             truncated=s.truncated, done=done, success=episode.success if done else None,
                             target_cells=episode.target_cells if done and reveal else None,
                             view=view)


@router.post("/expire", response_model=SessionEpisode)
def expire(participant: PlayingDep, db: DbDep, session: SessionDep, lives: LivesDep) -> SessionEpisode:
    """End the current trial when its time limit has run out (the page calls this when its countdown ends)."""
    protocol = _protocol(session, participant)
    e = _playing(session, participant)
    left = time_left(e, protocol)
    if left is None:
        raise HTTPException(409, "this search has no time limit")
    if not e.done:
        if left > 0.5:  # the page's clock may run a little ahead of the server's
            raise HTTPException(409, f"{left:.1f} s are left in this search")
        truncate_episode(db, session, lives, e.id)
        e = current_episode(session, participant)
    return episode_view(session, e, protocol, visited_aid(protocol, participant))


@router.post("/next", response_model=SessionState)
def next_episode(participant: PlayingDep, db: DbDep, session: SessionDep) -> SessionState:
    """Move on to the next practice or trial episode; only once the current one is over."""
    protocol = _protocol(session, participant)
    e = _playing(session, participant)
    if not e.done:
        raise HTTPException(409, "the current episode is not over yet")
    if participant.phase == "practice":
        i = participant.practice_index + 1
        if i < len(protocol.practice_levels):
            advance(db, session, participant, {"phase": "practice", "practice_index": i - 1}, practice_index=i)
        else:
            advance(db, session, participant, {"phase": "practice", "practice_index": i - 1}, phase="trials")
    else:
        i = participant.trial_index + 1
        if i < protocol.n_trials:
            advance(db, session, participant, {"phase": "trials", "trial_index": i - 1}, trial_index=i)
        else:
            advance(db, session, participant, {"phase": "trials", "trial_index": i - 1}, **after_trials(protocol))
    return state(session, participant, protocol)


@router.post("/events", response_model=EventsStored,
             responses={409: {"description": "before consent, after a withdrawal, or a session that timed out"},
                        429: {"description": "this participant's event quota is spent"}})
def events(body: EventsCreate, participant: PlayingDep, db: DbDep, session: SessionDep,
           settings: SettingsDep) -> EventsStored:
    """Browser events (focus, blur, keydown, visibility, ...), stored with the current episode.

    Only after consent, and not after a withdrawal (409). At most `events_per_participant`
    are stored per participant (429 beyond).
    """
    if participant.consent_at is None or participant.phase in ("consent", "declined"):
        raise HTTPException(409, "nothing is recorded before consent: give consent first (POST /api/session/consent)")
    if participant.phase == "withdrawn":
        raise HTTPException(409, "the participant has withdrawn: nothing more is recorded")
    e = current_episode(session, participant)
    now = models.utcnow()
    rows = [models.Event(participant_id=participant.id, episode_id=e.id if e else None, type=ev.type,
                         client_ts=ev.client_ts, server_ts=now, detail=ev.detail) for ev in body.events]
    if not rows:
        return EventsStored(stored=0)
    cap = settings.events_per_participant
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
    return EventsStored(stored=len(rows))


def check_answers(protocol: Protocol, answers: dict[str, Any]) -> None:
    questions = {q.id: q for q in protocol.questionnaire}
    unknown = sorted(set(answers) - set(questions))
    if unknown:
        raise HTTPException(422, f"unknown questionnaire items: {', '.join(unknown)}")
    for q in protocol.questionnaire:
        value = answers.get(q.id)
        if value is None or value == "":
            if q.required:
                raise HTTPException(422, f"questionnaire item {q.id!r} is required")
            continue
        if q.kind == "text":
            if not isinstance(value, str):
                raise HTTPException(422, f"questionnaire item {q.id!r} takes text")
        elif isinstance(value, bool) or not (
            value in q.options or (q.kind == "likert" and isinstance(value, int) and 1 <= value <= len(q.options))
        ):
            raise HTTPException(422, f"questionnaire item {q.id!r} must be one of: {', '.join(q.options)}")


@router.post("/questionnaire", response_model=SessionState)
def questionnaire(body: QuestionnaireCreate, participant: PlayingDep, db: DbDep, session: SessionDep) -> SessionState:
    """Submit the answers; the session completes and carries the completion code."""
    protocol = _protocol(session, participant)
    if participant.phase == "complete":
        return state(session, participant, protocol)
    if participant.phase != "questionnaire":
        raise HTTPException(409, f"the questionnaire comes after the trials; the session is in phase {participant.phase!r}")
    check_answers(protocol, body.answers)
    advance(db, session, participant, {"phase": "questionnaire"}, phase="complete", answers=body.answers,
            **completed(protocol))
    return state(session, participant, protocol)

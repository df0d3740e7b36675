"""The participant's session over HTTP: consent, instructions, practice, trials, questionnaire, completion.

The flow itself is `server.services.sessions`; these routes read the token and the front end, call it,
and answer. Every response is built from participant-safe shapes: no level, and target cells only for
an episode that is over. All calls need the participant's token.
"""

from __future__ import annotations

import base64
from typing import Annotated

from fastapi import APIRouter, Depends, Path, Request, Response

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
)
from server.api.hotpath import json_answer, openapi_body, read_json
from server.core import models
from server.core.live import current_view, view_at
from server.schemas import (
    ComprehensionCreate,
    EventsCreate,
    EventsStored,
    QuestionnaireCreate,
    SessionEpisode,
    SessionState,
    SessionStepCreate,
    SessionStepPublic,
)
from server.services import sessions as flow
from server.services.scenes import scene_png
from server.services.steps import step_async
from studies.protocol import Protocol
from vsearch_core.viz import encode_png

router = APIRouter(prefix="/session", tags=["session"])

CLIENT_HEADER = "x-vsearch-client"  # the 3D viewer sends "viser"; the play page sends nothing
PNG = {200: {"content": {"image/png": {}}, "description": "a PNG image"}}


def client_of(request: Request) -> str:
    """The front end a request came from: "viser" (vsearch view --play --study) or "page"."""
    return "viser" if request.headers.get(CLIENT_HEADER, "").strip().lower() == "viser" else "page"


def protocol_dep(request: Request, participant: ParticipantDep, session: SessionDep) -> Protocol:
    return flow.protocol_for(session, request.app.state.caches.protocols, participant)


def playing_participant(participant: ParticipantDep, protocol: Annotated[Protocol, Depends(protocol_dep)]
                        ) -> models.Participant:
    """The participant, unless its session timed out (409, saying so)."""
    flow.check_playing(protocol, participant)
    return participant


def playing_participant_img(request: Request, participant: ParticipantImgDep, session: SessionDep) -> models.Participant:
    flow.check_playing(flow.protocol_for(session, request.app.state.caches.protocols, participant), participant)
    return participant


ProtocolDep = Annotated[Protocol, Depends(protocol_dep)]
PlayingDep = Annotated[models.Participant, Depends(playing_participant)]
PlayingImgDep = Annotated[models.Participant, Depends(playing_participant_img)]


def _png(data: bytes) -> Response:
    return Response(data, media_type="image/png", headers={"Cache-Control": "no-store"})


@router.get("", response_model=SessionState)
def get_state(participant: ParticipantDep, session: SessionDep, protocol: ProtocolDep) -> SessionState:
    """Where the participant is: reloading the page resumes from this."""
    return flow.session_state(session, participant, protocol)


@router.post("/consent", response_model=SessionState,
             responses={409: {"description": "the study filled up or closed before this consent"}})
def consent(request: Request, participant: ParticipantDep, db: DbDep, session: SessionDep,
            protocol: ProtocolDep) -> SessionState:
    """Consent: the participant takes a place, its condition and its trial levels (server/services/places.py).

    A front end the protocol's `client` does not allow is refused here (409), before a place is taken."""
    flow.consent(db, session, participant, protocol, client_of(request))
    return flow.session_state(session, participant, protocol)


@router.post("/decline", response_model=SessionState)
def decline(participant: ParticipantDep, db: DbDep, session: SessionDep, protocol: ProtocolDep) -> SessionState:
    """Decline consent: the session ends with the protocol's no-consent code (and redirect)."""
    flow.decline(db, session, participant, protocol)
    return flow.session_state(session, participant, protocol)


@router.post("/withdraw", response_model=SessionState)
def withdraw(participant: ParticipantDep, db: DbDep, session: SessionDep, protocol: ProtocolDep) -> SessionState:
    """Withdraw at any point before the end: the protocol says whether the data are deleted or kept marked."""
    flow.withdraw(db, session, participant, protocol)
    return flow.session_state(session, participant, protocol)


@router.post("/instructions", response_model=SessionState)
def instructions_done(participant: PlayingDep, db: DbDep, session: SessionDep, protocol: ProtocolDep) -> SessionState:
    flow.instructions_done(db, session, participant, protocol)
    return flow.session_state(session, participant, protocol)


@router.post("/comprehension", response_model=SessionState)
def comprehension(body: ComprehensionCreate, participant: PlayingDep, db: DbDep, session: SessionDep,
                  protocol: ProtocolDep) -> SessionState:
    """Answer the check on the instructions: all right goes on to play, any wrong answer back to the instructions."""
    wrong = flow.comprehension(db, session, participant, protocol, body.answers)
    if wrong is None:
        return flow.session_state(session, participant, protocol)
    return flow.session_state(session, participant, protocol, comprehension_failed=bool(wrong),
                              comprehension_wrong=wrong)


@router.post("/episode", response_model=SessionEpisode)
def open_episode(request: Request, participant: PlayingDep, db: DbDep, session: SessionDep, lives: LivesDep,
                 protocol: ProtocolDep) -> SessionEpisode:
    """The current practice or trial episode: created on the first call, the same one after a reload.

    The episode records the front end that opened it (`client`: page or viser); one the protocol does not
    allow is 409."""
    return flow.open_episode(db, session, lives, participant, protocol, client_of(request))


@router.get("/episode/view.png", response_class=Response, responses=PNG)
def view(participant: PlayingImgDep, session: SessionDep, lives: LivesDep) -> Response:
    """The current 64×64 view (add `&seq=n` to bust caches)."""
    return _png(encode_png(current_view(session, lives, flow.playing(session, participant))))


@router.get("/episode/scene.png", response_class=Response, responses=PNG)
def scene(request: Request, participant: PlayingImgDep, session: SessionDep, caches: CachesDep) -> Response:
    """Feedback once the current episode is over: the full scene with the path and the targets (after a
    trial only where the protocol has `reveal = "trial"`)."""
    protocol = flow.protocol_for(session, caches.protocols, participant)
    return _png(scene_png(caches, flow.finished_scene_replay(session, participant, protocol)))


@router.get("/trials/{index}/scene.png", response_class=Response, responses=PNG)
def revealed_scene(index: Annotated[int, Path(ge=0, le=10_000)], participant: PlayingImgDep, session: SessionDep,
                   caches: CachesDep) -> Response:
    """A finished trial's scene with the path and the targets: only once the session is complete, and only
    where the protocol has `reveal = "end"` (or "trial")."""
    protocol = flow.protocol_for(session, caches.protocols, participant)
    return _png(scene_png(caches, flow.revealed_trial_replay(session, participant, protocol, index)))


@router.post("/steps", response_model=SessionStepPublic, openapi_extra=openapi_body(SessionStepCreate))
async def step(request: Request, x_participant_token: ParticipantToken = None) -> Response:
    """One key press as one step, idempotent by seq like /api/episodes/{id}/steps.

    Past a trial's time limit the trial is ended instead (409: fetch the session again). The usual press
    reads the database once (the participant and their episode, in one SELECT), has its step
    group-committed, and draws the new view from the cached engine."""
    body = await read_json(request, SessionStepCreate)
    app = request.app.state
    e, reveal = await app.db.run(lambda session: flow.episode_to_step(app.db, session, app.lives, app.caches.protocols,
                                                                      x_participant_token))
    episode, s = await step_async(app.db, app.commits, app.lives, e.id, body.seq, body.action, body.client_ts,
                                  kinds=flow.PARTICIPANT_KINDS)
    view = flow.cell_view(app.lives, episode, s.row, s.col)
    if view is None:  # no engine cached (another worker stepped it): rebuilt from the database
        view = await app.db.run(lambda session: view_at(session, app.lives, episode, s.row, s.col))
    return json_answer(flow.step_answer(episode, s, reveal, base64.b64encode(encode_png(view)).decode()))


async def step_direct(request: Request) -> Response | None:
    """`step` on the direct path (`server.api.hotpath.DirectRoutes`); a token FastAPI would refuse is left to it."""
    token = request.headers.get("x-participant-token")
    if token is not None and len(token) > PARTICIPANT_TOKEN_MAX:
        return None
    return await step(request, token)


@router.post("/expire", response_model=SessionEpisode)
def expire(participant: PlayingDep, db: DbDep, session: SessionDep, lives: LivesDep,
           protocol: ProtocolDep) -> SessionEpisode:
    """End the current trial when its time limit has run out (the page calls this when its countdown ends)."""
    return flow.expire(db, session, lives, participant, protocol)


@router.post("/next", response_model=SessionState)
def next_episode(participant: PlayingDep, db: DbDep, session: SessionDep, protocol: ProtocolDep) -> SessionState:
    """Move on to the next practice or trial episode; only once the current one is over."""
    flow.next_episode(db, session, participant, protocol)
    return flow.session_state(session, participant, protocol)


@router.post("/events", response_model=EventsStored,
             responses={409: {"description": "before consent, after a withdrawal, or a session that timed out"},
                        429: {"description": "this participant's event quota is spent"}})
def events(body: EventsCreate, participant: PlayingDep, db: DbDep, session: SessionDep,
           settings: SettingsDep) -> EventsStored:
    """Browser events (focus, blur, keydown, visibility, ...), stored with the current episode.

    Only after consent, and not after a withdrawal (409). At most `events_per_participant`
    are stored per participant (429 beyond).
    """
    return EventsStored(stored=flow.store_events(db, session, participant, body.events, settings.events_per_participant))


@router.post("/questionnaire", response_model=SessionState)
def questionnaire(body: QuestionnaireCreate, participant: PlayingDep, db: DbDep, session: SessionDep,
                  protocol: ProtocolDep) -> SessionState:
    """Submit the answers; the session completes and carries the completion code."""
    flow.submit_questionnaire(db, session, participant, protocol, body.answers)
    return flow.session_state(session, participant, protocol)

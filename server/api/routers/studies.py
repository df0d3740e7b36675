"""Studies: create from a protocol (admin), read the public part, join as a participant, export."""

from __future__ import annotations

import hashlib
import hmac
import logging
import secrets
from typing import Annotated, Literal

import numpy as np
from fastapi import APIRouter, Header, HTTPException, Path, Query, Request, Response
from fastapi.responses import PlainTextResponse
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError

from server.api.deps import AdminDep, CachesDep, DbDep, SessionDep, Slug
from server.api.security import client_key
from server.core import models
from server.core.live import new_engine
from server.schemas import ParticipantCreate, ParticipantJoined, StudyAdmin, StudyCreate, StudyPublic
from server.services.places import earlier_participation, once_only_message
from server.services.scenes import cached_scene
from server.services.studies import all_studies, study_admin, study_public
from server.services.study_store import (
    StudyExists,
    create_study,
    export_tables,
    join_refusal,
    protocol_of,
    study_by_slug,
)
from studies.assignment import new_order_seed
from studies.export import TABLES, codebook_markdown, design_markdown, export_view, to_csv, to_json
from studies.protocol import DEFAULT_EXAMPLE_START
from vsearch_core.envs.specs import make_spec
from vsearch_core.scenes.terrain import TREE_RGB
from vsearch_core.viz import draw_path, encode_png

router = APIRouter(prefix="/studies", tags=["studies"])
log = logging.getLogger("vsearch.server")


@router.post("", status_code=201, response_model=StudyAdmin)
def new_study(body: StudyCreate, _: AdminDep, db: DbDep, session: SessionDep) -> StudyAdmin:
    """Create a study from protocol TOML text (409 if its slug exists)."""
    try:
        study = create_study(db, session, body.protocol)
    except StudyExists as err:
        raise HTTPException(409, f"a study with slug {err} already exists") from None
    return study_admin(session, study)


@router.get("", response_model=list[StudyAdmin])
def list_studies(_: AdminDep, session: SessionDep) -> list[StudyAdmin]:
    return all_studies(session)


@router.get("/{slug}", response_model=StudyPublic)
def read_study(slug: Slug, session: SessionDep) -> StudyPublic:
    """What the play page needs before joining: texts, counts, questionnaire. No levels, no answers."""
    return study_public(study_by_slug(session, slug), session)


@router.get("/{slug}/examples/{k}.png", response_class=Response,
            responses={200: {"content": {"image/png": {}}, "description": "a PNG image"}})
def example_scene(slug: Slug, k: Annotated[int, Path(ge=0, le=100)], session: SessionDep, caches: CachesDep) -> Response:
    """Full example scene k (a training level, never a trial) with its targets marked."""
    study = study_by_slug(session, slug)
    p = protocol_of(study)
    if k >= p.n_examples:
        raise HTTPException(404, f"this study has {p.n_examples} example scenes (0..{p.n_examples - 1})")
    spec = make_spec(p.env, p.grid)
    scene = cached_scene(caches, p.env, tuple(p.grid), p.example_levels[k])
    image = draw_path(scene.image, [], p.grid,
                      target_cells=[tuple(c) for c in scene.target_cells.tolist()], wrap_cols=spec.wrap_cols)
    return Response(encode_png(image), media_type="image/png", headers={"Cache-Control": "public, max-age=86400"})


def _example_views(env: str, grid: tuple[int, int], level: int) -> dict[str, bytes]:
    """One view with a target in it and one without, from an example scene (a training level)."""
    spec = make_spec(env, grid)
    engine = new_engine(spec, level)
    views = engine.pool.views[int(engine.slot[0])]
    targets = {tuple(int(v) for v in c) for c in engine.targets[0]}
    with_target = sorted(targets)[0]
    # a likely-looking cell without a target, to show that one can still be empty: on terrain the
    # one with the most trees (targets stand on the tree line), elsewhere the most coloured (bluest)
    def likely(cell: tuple[int, int]) -> float:
        view = views[cell]
        return float(np.all(view == TREE_RGB, axis=-1).sum()) if env == "terrain" else -float(view.mean())

    empty = max(((r, c) for r in range(grid[0]) for c in range(grid[1]) if (r, c) not in targets), key=likely)
    return {"target": encode_png(views[with_target]), "empty": encode_png(views[empty])}


@router.get("/{slug}/example-views/{which}.png", response_class=Response,
            responses={200: {"content": {"image/png": {}}, "description": "a PNG image"}})
def example_view(slug: Slug, which: Literal["target", "empty"], session: SessionDep, caches: CachesDep) -> Response:
    """What one view looks like with a target in it, and without (from example scene 0, a training level)."""
    p = protocol_of(study_by_slug(session, slug))
    level = p.example_levels[0] if p.example_levels else DEFAULT_EXAMPLE_START
    grid = tuple(p.grid)
    png = caches.example_views.get((p.env, grid, level), lambda: _example_views(p.env, grid, level))[which]
    return Response(png, media_type="image/png", headers={"Cache-Control": "public, max-age=86400"})


def _digest(value: str) -> str:
    return hashlib.sha256(value.encode()).hexdigest()


def _proves(existing: models.Participant, token: str | None, panel_session: str | None) -> bool:
    """Whether the joiner holds the participant's token, or the panel session id stored at its first join."""
    if token and hmac.compare_digest(token.encode(), existing.token.encode()):
        return True
    return bool(panel_session and existing.panel_session
                and hmac.compare_digest(_digest(panel_session).encode(), existing.panel_session.encode()))


@router.post("/{slug}/participants", status_code=201, response_model=ParticipantJoined,
             responses={409: {"description": "the study is closed or full, or this pid has taken part already"},
                        429: {"description": "too many joins from this client per minute (Retry-After)"}})
def join(slug: Slug, body: ParticipantCreate, request: Request, response: Response, db: DbDep, session: SessionDep,
         x_participant_token: Annotated[str | None, Header(max_length=128)] = None) -> ParticipantJoined:
    """Join with the panel's participant id.

    The same pid resumes (200, the same token) only with proof: the participant token
    (`token` or the X-Participant-Token header) or the panel session id given at the
    first join. Without proof a taken pid gets exactly the answer an unknown pid gets:
    a new participant of its own (stored as `<pid>#<suffix>` with `claimed_pid`, and
    logged for the study owner), never the other person's session. A pid whose
    participation is over (complete, withdrawn, declined, timed out) cannot start again
    (409); with proof it resumes, and its session shows how it ended.

    A join holds no place: the place, the condition and the trial levels come with consent.
    """
    study = study_by_slug(session, slug)
    request.app.state.join_buckets.check(client_key(request), "joins from this client")
    q = select(models.Participant).where(models.Participant.study_id == study.id, models.Participant.pid == body.pid)
    existing = session.scalar(q)
    proof = body.token or x_participant_token
    if existing is not None and _proves(existing, proof, body.panel_session):
        response.status_code = 200
        return ParticipantJoined(participant_id=existing.id, token=existing.token, resumed=True)
    protocol = protocol_of(study)
    earlier = earlier_participation(session, study, body.pid)
    if earlier is not None:
        raise HTTPException(409, once_only_message(protocol, earlier))
    preview = protocol.preview or body.pid.startswith("guest-")
    for attempt in range(3):
        taken = existing is not None or attempt > 0
        pid = f"{body.pid[:119]}#{secrets.token_hex(4)}" if taken else body.pid
        participant = models.Participant(
            id=models.new_id(), study_id=study.id, pid=pid, token=secrets.token_urlsafe(24),
            order_seed=new_order_seed(), phase=models.Phase.CONSENT, created_at=models.utcnow(), seen_at=models.utcnow(),
            # the panel session id resumes this participant, so only its hash is kept (never exported)
            panel_session=_digest(body.panel_session) if body.panel_session else None, panel_study=body.panel_study,
            panel_assignment=body.assignment_id, panel_hit=body.hit_id,
            status=models.Status.PREVIEW if preview else models.Status.ACTIVE, claimed_pid=body.pid if taken else None)
        try:
            with db.transaction(session):
                # a closed or full study is told at once; consent takes the place (server/services/places.py)
                refusal = join_refusal(session, study)
                if refusal is not None:
                    raise HTTPException(409, refusal + "; thank you for your interest")
                session.add(participant)
        except IntegrityError:  # the pid was taken meanwhile (or, vanishingly rarely, the suffix)
            session.rollback()
            existing = session.scalar(q)
            if existing is not None and _proves(existing, proof, body.panel_session):
                response.status_code = 200
                return ParticipantJoined(participant_id=existing.id, token=existing.token, resumed=True)
            continue
        if taken:
            log.warning("study %s: pid %r joined again without its token or panel session; gave them a new "
                        "participant %s (pid %r) instead of the existing one", slug, body.pid, participant.id, pid)
        return ParticipantJoined(participant_id=participant.id, token=participant.token, resumed=False)
    raise HTTPException(409, "could not create the participant; try again")


@router.get("/{slug}/export", responses={200: {"content": {"application/json": {}, "text/csv": {}, "text/markdown": {}}}})
def export(slug: Slug, _: AdminDep, session: SessionDep,
           format: Annotated[Literal["json", "csv", "codebook"], Query()] = "json",
           table: Annotated[Literal["participants", "episodes", "steps", "events", "trials"] | None, Query()] = None,
           of: Annotated[Literal["csv", "json"], Query()] = "csv",
           ) -> Response:
    """The study's data: JSON (all tables, or one), CSV (one table, participants by default), or the
    codebook (Markdown: every column's type, unit and meaning; one table's with `table`) of the CSV
    files, or of the JSON export with `of=json`.

    `trials` is the tidy table: one row per trial episode with its participant's answers.
    """
    study = study_by_slug(session, slug)
    protocol = protocol_of(study)
    questions = {q.id: q.text for q in protocol.questionnaire}
    if format == "codebook":
        text = codebook_markdown(questions, study=slug, tables=(table,) if table else TABLES,
                                 design=design_markdown(protocol), fmt=of)
        return PlainTextResponse(text, media_type="text/markdown",
                                 headers={"Content-Disposition": f'inline; filename="{slug}-codebook.md"'})
    tables = export_view(export_tables(session, study), list(questions))
    if format == "csv":
        name = table or "participants"
        return PlainTextResponse(to_csv(name, tables[name], questionnaire_ids=list(questions)), media_type="text/csv",
                                 headers={"Content-Disposition": f'attachment; filename="{slug}-{name}.csv"'})
    chosen = {table: tables[table]} if table else {t: tables[t] for t in TABLES}
    return Response(to_json(chosen, study=slug), media_type="application/json")

"""Where a participant stands: the (kind, index) slot of their phase and its episode."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from server.core import models

PLAY_PHASES = {"practice": "practice", "trials": "trial"}


def current_slot(participant: models.Participant) -> tuple[str, int] | None:
    """(episode kind, index) the participant is on, if they are in a playing phase."""
    kind = PLAY_PHASES.get(participant.phase)
    if kind is None:
        return None
    return kind, participant.practice_index if kind == "practice" else participant.trial_index


def current_episode(session: Session, participant: models.Participant) -> models.Episode | None:
    slot = current_slot(participant)
    if slot is None:
        return None
    return session.scalar(select(models.Episode).where(
        models.Episode.participant_id == participant.id, models.Episode.kind == slot[0], models.Episode.index == slot[1]))

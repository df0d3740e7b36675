"""Schemathesis over /openapi.json: generated requests to every operation never get a 5xx."""

from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis import GenerationMode
from schemathesis.checks import not_a_server_error

from server.api.main import create_app
from server.core.settings import Settings

ADMIN_TOKEN = "schema-admin"
PARTICIPANT_TOKEN = "schema-participant"
HEADERS = {"Authorization": f"Bearer {ADMIN_TOKEN}", "X-Participant-Token": PARTICIPANT_TOKEN}


def _add_participant(app) -> None:
    """A participant of the demo study already in its trials, so the session endpoints get past the token check."""
    from server.core import models

    with app.state.db.session() as s:
        study = s.query(models.Study).filter_by(slug="demo").one()
        s.add(models.Participant(study_id=study.id, pid="schema", token=PARTICIPANT_TOKEN, order_seed=7,
                                 phase="trials"))
        s.commit()


@pytest.fixture(scope="module")
def api_schema(tmp_path_factory):
    """The app on its own database, built when the tests run (not at import)."""
    where = tmp_path_factory.mktemp("schema")
    app = create_app(Settings(database_url=f"sqlite:///{where / 'schema.db'}", admin_token=ADMIN_TOKEN,
                              runs_dir=where / "runs"))
    _add_participant(app)
    loaded = schemathesis.openapi.from_asgi("/openapi.json", app)
    loaded.config.generation.update(modes=[GenerationMode.POSITIVE, GenerationMode.NEGATIVE])  # valid and invalid
    return loaded


schema = schemathesis.pytest.from_fixture("api_schema")


@schema.parametrize()
@settings(max_examples=8, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large,
                                 HealthCheck.function_scoped_fixture])
def test_no_server_errors(case):
    case.call_and_validate(headers=HEADERS, checks=[not_a_server_error])

"""The API suite (tests/test_server_api.py) against a throwaway PostgreSQL server.

Every test of that module that plays through its `app`/`client` fixtures runs here again with
the app on a fresh PostgreSQL database; those that open their own SQLite files stay there.
Skipped, with the reason, where PostgreSQL cannot start.
"""

from __future__ import annotations

import inspect

import pytest
import test_server_api
from postgres_server import new_database, postgres  # noqa: F401  (a fixture)

from server.api.main import create_app
from server.core.settings import Settings

for _name, _test in vars(test_server_api).items():
    if _name.startswith("test_") and callable(_test) and {"app", "client"} & set(inspect.signature(_test).parameters):
        globals()[_name] = _test
new_episode = test_server_api.new_episode


@pytest.fixture
def app(tmp_path, postgres):
    return create_app(Settings(database_url=new_database(postgres), admin_token="test-admin",
                               runs_dir=tmp_path / "runs", data_dir=str(tmp_path / "test.db.data")))


@pytest.fixture
def client(app):
    from fastapi.testclient import TestClient

    with TestClient(app) as c:
        yield c

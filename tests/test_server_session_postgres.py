"""The participant flow (tests/test_server_session.py) against a throwaway PostgreSQL server.

Its tests that use the `client` fixture run again here with the app on a fresh PostgreSQL
database. Skipped, with the reason, where PostgreSQL cannot start.
"""

from __future__ import annotations

import inspect

import pytest
import test_server_session
from fastapi.testclient import TestClient
from postgres_server import new_database, postgres  # noqa: F401  (a fixture)

from server.api.main import create_app
from server.core.settings import Settings

for _name, _test in vars(test_server_session).items():
    if _name.startswith("test_") and callable(_test) and "client" in inspect.signature(_test).parameters:
        globals()[_name] = _test


@pytest.fixture
def client(tmp_path, postgres):
    app = create_app(Settings(database_url=new_database(postgres), admin_token="test-admin",
                              data_dir=str(tmp_path / "study.db.data")))
    with TestClient(app) as c:
        yield c

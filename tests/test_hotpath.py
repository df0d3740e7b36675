"""`server.api.hotpath.DirectRoutes`: key presses go straight to their endpoint and are answered as the router would."""

from __future__ import annotations

import pytest
from fastapi import FastAPI, HTTPException, Request
from fastapi.responses import JSONResponse
from fastapi.testclient import TestClient

from server.api.hotpath import DirectRoutes, json_answer


class Teapot(Exception):
    pass


def direct_app(calls: list[str]) -> FastAPI:
    app = FastAPI()

    async def press(request: Request, thing_id: str):
        calls.append(f"direct {thing_id}")
        body = await request.json()
        if thing_id == "missing":
            raise HTTPException(404, "no such thing")
        if thing_id == "teapot":
            raise Teapot()
        if thing_id == "bug":
            raise RuntimeError("a bug")
        return json_answer({"thing": thing_id, "seq": body["seq"], "path": "direct"})

    async def declining(request: Request, thing_id: str):
        calls.append(f"declined {thing_id}")
        return None

    @app.post("/api/things/{thing_id}/press")
    async def routed(thing_id: str) -> dict:
        calls.append(f"router {thing_id}")
        return {"thing": thing_id, "path": "router"}

    @app.post("/api/other/{thing_id}")
    async def other(thing_id: str) -> dict:
        calls.append(f"router other {thing_id}")
        return {"path": "router"}

    @app.exception_handler(Teapot)
    async def _teapot(request: Request, exc: Teapot):
        return JSONResponse({"detail": "short and stout"}, status_code=418)

    @app.exception_handler(Exception)
    async def _bug(request: Request, exc: Exception):
        return JSONResponse({"detail": "internal server error"}, status_code=500)

    app.add_middleware(DirectRoutes, routes=[("POST", "/api/things/{thing_id}/press", press),
                                             ("POST", "/api/other/{thing_id}", declining)])
    return app


@pytest.fixture()
def client_and_calls():
    calls: list[str] = []
    with TestClient(direct_app(calls), raise_server_exceptions=False) as client:
        yield client, calls


def test_a_matching_request_skips_the_router(client_and_calls):
    client, calls = client_and_calls
    r = client.post("/api/things/a1/press", json={"seq": 3})
    assert r.status_code == 200 and r.json() == {"thing": "a1", "seq": 3, "path": "direct"}
    assert calls == ["direct a1"]


def test_other_methods_and_paths_go_to_the_router(client_and_calls):
    client, calls = client_and_calls
    assert client.get("/api/things/a1/press").status_code == 405  # the router's answer for a wrong method
    assert client.post("/api/things/a1/press/extra").status_code == 404
    assert client.post("/api/things/a/b/press").status_code == 404  # a path param never spans a slash
    assert calls == []


def test_exceptions_are_answered_by_the_apps_handlers(client_and_calls):
    client, calls = client_and_calls
    r = client.post("/api/things/missing/press", json={"seq": 1})
    assert (r.status_code, r.json()) == (404, {"detail": "no such thing"})
    r = client.post("/api/things/teapot/press", json={"seq": 1})
    assert (r.status_code, r.json()) == (418, {"detail": "short and stout"})
    r = client.post("/api/things/bug/press", json={"seq": 1})  # no handler of its own: the server-error one
    assert (r.status_code, r.json()) == (500, {"detail": "internal server error"})
    assert calls == ["direct missing", "direct teapot", "direct bug"]


def test_an_endpoint_that_declines_leaves_the_request_to_the_router(client_and_calls):
    client, calls = client_and_calls
    r = client.post("/api/other/x9")
    assert r.status_code == 200 and r.json() == {"path": "router"}
    assert calls == ["declined x9", "router other x9"]


def test_the_served_app_answers_key_presses_on_the_direct_path(tmp_path):
    """In the real app: steps work, errors read as before, and a token FastAPI would refuse still gets its 422."""
    from server.api.main import create_app
    from server.core.settings import Settings

    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'v.db'}", admin_token="test-admin", runs_dir=tmp_path / "runs"))
    direct = [m for m in app.user_middleware if m.cls is DirectRoutes]
    assert len(direct) == 1
    with TestClient(app) as client:
        eid = client.post("/api/episodes", json={"env": "gaussian", "level": 1_000_000_000}).json()["id"]
        r = client.post(f"/api/episodes/{eid}/steps", json={"seq": 1, "action": "UP"})
        assert r.status_code == 200 and r.json()["seq"] == 1
        r = client.post(f"/api/episodes/{eid}/steps", json={"seq": 2, "action": "JUMP"})
        assert r.status_code == 422 and "action" in r.json()["detail"]
        r = client.post("/api/episodes/nope/steps", json={"seq": 1, "action": "UP"})
        assert r.status_code == 404
        r = client.post("/api/session/steps", json={"seq": 1, "action": "UP"}, headers={"X-Participant-Token": "t" * 129})
        assert r.status_code == 422 and "x-participant-token" in r.json()["detail"]
        r = client.post("/api/session/steps", json={"seq": 1, "action": "UP"}, headers={"X-Participant-Token": "t" * 20})
        assert r.status_code in (401, 403, 404) and "detail" in r.json()


def test_under_a_root_path_the_route_is_matched_below_the_prefix():
    calls: list[str] = []
    with TestClient(direct_app(calls), root_path="/vs") as client:
        r = client.post("/vs/api/things/a1/press", json={"seq": 2})
        assert r.status_code == 200 and r.json()["path"] == "direct"
    assert calls == ["direct a1"]

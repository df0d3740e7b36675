"""The key-press path's plumbing: a JSON body read by hand and an answer written by hand.

A step is the request people wait on, and the one a study sends hundreds of times a second.
FastAPI's generic machinery for it (solving a body parameter and four dependencies, a trip to
the thread pool, validating the response against its model) cost more than the step itself:
in-process, 2.9 ms of CPU a step against 1.2 ms without it (`benchmarks/serve_load.py`
measures the served figure). These endpoints are `async def`, read their model with pydantic's
own JSON parser, run the database work through `Database.run`, and return bytes. Their request
and response models still document them in /docs (`openapi_body`, `response_model`).

`DirectRoutes` then hands these requests straight to their endpoint, past FastAPI's router:
matching a request against the routers and wrapping it for the endpoint cost twice the
endpoint's own CPU (py-spy on one worker at saturation: 31 % of the worker's CPU between
`Router.__call__` and the step endpoint, 14 % in the endpoint).
"""

from __future__ import annotations

import inspect
import json
import re
from collections.abc import Awaitable, Callable

from fastapi import Request, Response
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, ValidationError

JSON = "application/json"


async def read_json(request: Request, model: type[BaseModel]) -> BaseModel:
    """The body as `model`; invalid JSON or fields answer 422 exactly as a FastAPI body parameter would."""
    raw = await request.body()
    try:
        return model.model_validate_json(raw or b"null")
    except ValidationError as exc:
        errors = []
        for e in exc.errors(include_url=False):
            e = dict(e)
            e["loc"] = ("body", *e.get("loc", ()))
            e.pop("ctx", None)  # may hold the exception object itself, which is not JSON
            errors.append(e)
        raise RequestValidationError(errors) from None


def openapi_body(model: type[BaseModel]) -> dict:
    """`openapi_extra` documenting `model` as the required JSON body of an endpoint that reads it itself."""
    return {"requestBody": {"required": True, "content": {JSON: {"schema": model.model_json_schema()}}}}


def json_answer(payload: dict | BaseModel, status_code: int = 200) -> Response:
    """`payload` (a model, or plain JSON types only) as the response body, without a response-model pass."""
    if isinstance(payload, BaseModel):
        body = payload.model_dump_json().encode()
    else:
        body = json.dumps(payload, separators=(",", ":")).encode()
    return Response(body, status_code=status_code, media_type=JSON)


# An endpoint on the direct path: (request=, **path params) -> its response, or None, before it
# has read the body, for a request it leaves to the framework (which then answers it in full).
DirectEndpoint = Callable[..., Awaitable[Response | None]]


class DirectRoutes:
    """ASGI middleware: requests matching one of `routes` go straight to their endpoint.

    It sits inside the body and concurrency limits, so they still apply, and outside FastAPI's
    router. An exception the endpoint raises is answered by the app's own handler for it, as the
    router would; one without a handler (a bug) goes on to the server-error middleware. The same
    paths stay routed in FastAPI too, for /docs and for the requests an endpoint declines.

        routes: (method, path with {name} params as in FastAPI, endpoint)
    """

    def __init__(self, app, routes: list[tuple[str, str, DirectEndpoint]]):
        self.app = app
        self.routes = [(method, re.compile(re.sub(r"\{(\w+)\}", r"(?P<\1>[^/]+)", path)), endpoint)
                       for method, path, endpoint in routes]

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http":
            path = scope["path"]
            root = scope.get("root_path", "")
            if root and path.startswith(root + "/"):  # the app mounted under a prefix (--root-path)
                path = path[len(root):]
            for method, pattern, endpoint in self.routes:
                if scope["method"] == method and (match := pattern.fullmatch(path)):
                    request = Request(scope, receive, send)
                    response = await self._answer(request, endpoint, match.groupdict())
                    if response is not None:
                        return await response(scope, receive, send)
                    break
        await self.app(scope, receive, send)

    @staticmethod
    async def _answer(request: Request, endpoint: DirectEndpoint, params: dict) -> Response | None:
        try:
            return await endpoint(request=request, **params)
        except Exception as exc:
            handler = _handler_for(request.app.exception_handlers, exc)
            if handler is None:
                raise
            answer = handler(request, exc)
            return await answer if inspect.isawaitable(answer) else answer


def _handler_for(handlers: dict, exc: Exception):
    """The app's handler for `exc`'s nearest class, as Starlette's ExceptionMiddleware picks it;
    the catch-all `Exception` handler is the server-error middleware's, so it is skipped here."""
    for cls in type(exc).__mro__:
        if cls is Exception:
            return None
        if cls in handlers:
            return handlers[cls]
    return None

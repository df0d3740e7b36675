"""The key-press path's plumbing: a JSON body read by hand and an answer written by hand.

A step is the request people wait on, and the one a study sends hundreds of times a second.
FastAPI's generic machinery for it (solving a body parameter and four dependencies, a trip to
the thread pool, validating the response against its model) cost more than the step itself:
in-process, 2.9 ms of CPU a step against 1.2 ms without it (`benchmarks/serve_load.py`
measures the served figure). These endpoints are `async def`, read their model with pydantic's
own JSON parser, run the database work through `Database.run`, and return bytes. Their request
and response models still document them in /docs (`openapi_body`, `response_model`).
"""

from __future__ import annotations

import json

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

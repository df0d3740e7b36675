"""Baselines, shipped policies and uploaded checkpoints (uploads need the admin token)."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

from fastapi import APIRouter, File, HTTPException, UploadFile
from fastapi.concurrency import run_in_threadpool
from sqlalchemy import select

from server.api.deps import AdminDep, DbDep, SessionDep, SettingsDep
from server.core import models
from server.core.checkpoints import CheckpointRefused, inspect_checkpoint
from server.core.files import private_dir
from server.schemas import PolicyPublic, PolicyUploaded
from server.services.players import LOAD_ERRORS, checkpoint_path, shipped_envs, shipped_status
from vsearch_core.agents.checkpoint import agent_from_checkpoint, load_checkpoint
from vsearch_core.baselines import BASELINES
from vsearch_core.envs.specs import ENV_NAMES, SpecError
from vsearch_core.policies import TRAINED_KINDS

router = APIRouter(prefix="/policies", tags=["policies"])
ZIP_MAGIC = b"PK\x03\x04"  # torch.save writes a zip archive


@router.get("", response_model=list[PolicyPublic])
def list_policies(session: SessionDep) -> list[PolicyPublic]:
    out = []
    for name, cls in BASELINES.items():
        out.append(PolicyPublic(name=name, kind="baseline", envs=list(cls.envs or ENV_NAMES), available=True))
    for kind in TRAINED_KINDS:
        envs = shipped_envs(kind)
        detail = None if envs else shipped_status(kind, ENV_NAMES[0])[1]
        out.append(PolicyPublic(name=kind, kind="shipped", envs=envs, available=bool(envs), detail=detail))
    for p in session.scalars(select(models.Policy).order_by(models.Policy.created_at)):
        trained = f"{p.kind} agent for {p.env} {p.grid_h}x{p.grid_w}, " if p.kind else ""
        out.append(PolicyPublic(name=p.id, kind="uploaded", envs=[p.env] if p.env else list(ENV_NAMES), available=True,
                                id=p.id, size=p.size, created_at=p.created_at, detail=f"{trained}uploaded as {p.name}"))
    return out


def checkpoint_facts(blob: bytes, tensor_limit: int) -> dict:
    """kind, env and grid of an uploaded checkpoint, checked before anything loads it (see server/core/checkpoints.py)."""
    try:
        checked = inspect_checkpoint(blob, tensor_limit=tensor_limit)
    except CheckpointRefused as err:
        raise HTTPException(422, str(err)) from None
    m = checked.meta
    return {"kind": m.kind, "env": m.env, "grid_h": m.grid[0], "grid_w": m.grid[1]}


def load_check(path: Path, label: str) -> None:
    """The real, weights-only load of a file that passed the inspection (never runs code from it)."""
    try:
        agent_from_checkpoint(load_checkpoint(path))
    except SpecError as err:
        raise HTTPException(422, str(err).replace(str(path), label)) from None
    except LOAD_ERRORS as err:  # what a wrong file provokes is the uploader's problem; other errors are bugs
        raise HTTPException(422, f"checkpoint {label} does not load ({type(err).__name__})") from None


@router.post("", status_code=201, response_model=PolicyUploaded)
async def upload_policy(_: AdminDep, db: DbDep, session: SessionDep, settings: SettingsDep,
                        file: UploadFile = File(..., description="a checkpoint written by torch.save (.pt)")) -> PolicyUploaded:
    """Store an uploaded checkpoint; evaluate it later by passing its `id` as `agent`."""
    name = file.filename or "checkpoint.pt"
    if not name.endswith(".pt"):
        raise HTTPException(422, "upload a .pt checkpoint file")
    blob = await file.read(settings.upload_limit + 1)
    if len(blob) > settings.upload_limit:
        raise HTTPException(413, f"checkpoint too large; the limit is {settings.upload_limit} bytes")
    if not blob.startswith(ZIP_MAGIC):
        raise HTTPException(422, "this is not a torch checkpoint (expected the zip format torch.save writes)")
    # the checks and the weights-only load run in a worker thread, never on the event loop
    return await run_in_threadpool(store_upload, blob, name, db, session, settings)


def store_upload(blob: bytes, name: str, db, session, settings) -> PolicyUploaded:
    facts = checkpoint_facts(blob, settings.checkpoint_tensor_limit)  # validated before anything is written
    policy = models.Policy(id=models.new_id(), name=re.sub(r"[^A-Za-z0-9_.-]", "_", name)[-128:], size=len(blob),
                           sha256=hashlib.sha256(blob).hexdigest(), **facts)
    path = checkpoint_path(settings.resolved_data_dir(), policy.id)
    private_dir(path.parent)
    tmp = path.with_suffix(".part")
    stored = False
    try:
        tmp.write_bytes(blob)
        load_check(tmp, name)
        tmp.replace(path)
        stored = True
        with db.transaction(session):
            session.add(policy)
    except BaseException:
        session.rollback()
        tmp.unlink(missing_ok=True)
        if stored:
            path.unlink(missing_ok=True)
        raise
    return PolicyUploaded(id=policy.id, name=policy.name, size=policy.size, sha256=policy.sha256)

"""Baselines, shipped policies and uploaded checkpoints (uploads need the admin token)."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

from fastapi import APIRouter, File, HTTPException, UploadFile
from sqlalchemy import select

from vsearch_core.baselines import BASELINES
from vsearch_core.envs.specs import ENV_NAMES, SpecError
from vsearch_core.policies import TRAINED_KINDS

from .. import models
from ..deps import AdminDep, DbDep, SessionDep, SettingsDep
from ..players import checkpoint_path, shipped_envs, shipped_status
from ..schemas import PolicyPublic, PolicyUploaded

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


def checkpoint_facts(path: Path) -> dict:
    """kind, env and grid from a checkpoint file; SpecError if it is not a vsearch agent checkpoint."""
    try:
        from vsearch_core.agents.checkpoint import load_checkpoint
    except ImportError:  # without the agents package the file is kept unchecked, and checked when played
        return {}
    ckpt = load_checkpoint(path)  # weights_only: loading never runs code from the file
    return {"kind": ckpt["kind"], "env": ckpt["env"], "grid_h": int(ckpt["grid"][0]), "grid_w": int(ckpt["grid"][1])}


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
    policy = models.Policy(id=models.new_id(), name=re.sub(r"[^A-Za-z0-9_.-]", "_", name)[-128:], size=len(blob),
                           sha256=hashlib.sha256(blob).hexdigest())
    path = checkpoint_path(settings.resolved_data_dir(), policy.id)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".part")
    tmp.write_bytes(blob)
    try:
        facts = checkpoint_facts(tmp)
    except SpecError as err:
        tmp.unlink(missing_ok=True)
        raise HTTPException(422, str(err).replace(str(tmp), name)) from None
    for key, value in facts.items():
        setattr(policy, key, value)
    tmp.replace(path)
    with db.writing():
        session.add(policy)
        session.commit()
    return PolicyUploaded(id=policy.id, name=policy.name, size=policy.size, sha256=policy.sha256)

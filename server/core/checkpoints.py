"""Checking an uploaded checkpoint before anything loads it: archive, metadata, tensor sizes.

`torch.save` writes a zip archive of uncompressed ("stored") records: `data.pkl`, the
pickled dict, and one record per tensor storage. Everything here reads only that
archive's directory and its pickle, through an unpickler whose every global is an
inert stand-in, so no code from the file runs and no tensor is materialised:

1. every record is stored, not compressed, and the records fit in the file (a
   deflated zip bomb is refused before a byte of it is expanded);
2. the pickled dict is validated with `CheckpointMeta` (format, version, kind, env,
   grid, a string-keyed arch, a state dict of tensors) before any file is written;
3. the storages it refers to add up to at most `tensor_limit` bytes, and each one has
   a record of exactly its size;
4. the network the metadata describes is built on torch's `meta` device (no memory)
   and its parameter shapes must equal the state dict's.

Only then does the caller load it for real, with torch's weights-only loader.
"""

from __future__ import annotations

import io
import pickle
import warnings
import zipfile
from collections import OrderedDict
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictInt, ValidationError

from vsearch_core.envs.specs import ENV_NAMES, SpecError
from vsearch_core.policies import TRAINED_KINDS

CHECKPOINT_FORMAT = "vsearch-agent"
CHECKPOINT_VERSION = 1  # the newest format vsearch_core.agents.checkpoint writes
MAX_RECORDS = 4096
MAX_PICKLE_BYTES = 4 * 1024 * 1024


class CheckpointRefused(ValueError):
    """The upload is not a checkpoint this server will load; the message says why (a 4xx)."""


@dataclass(frozen=True)
class StorageRef:
    key: str
    type_name: str
    numel: int
    nbytes: int


@dataclass(frozen=True)
class TensorMeta:
    """A tensor as the pickle describes it: its storage, dtype name and shape (no data)."""

    storage: StorageRef
    shape: tuple[int, ...]


class _Inert:
    """Stands in for any global the pickle names: accepts every call and keeps nothing."""

    def __init__(self, *args, **kwargs):
        pass

    def __setstate__(self, state):
        pass

    def append(self, item):
        pass

    def extend(self, items):
        pass

    def __setitem__(self, key, value):
        pass


def _element_size(type_name: str) -> int | None:
    import torch

    storage_type = getattr(torch, type_name, None)
    if storage_type is torch.UntypedStorage:
        return 1
    with warnings.catch_warnings():  # the legacy storage classes warn that they are deprecated
        warnings.simplefilter("ignore")
        dtype = getattr(storage_type, "dtype", None)
    if not isinstance(dtype, torch.dtype):
        return None
    return torch.empty(0, dtype=dtype).element_size()


class _StorageType:
    def __init__(self, name: str):
        self.name = name


def _rebuild_tensor(storage, offset, size, stride, *args, **kwargs):
    if not isinstance(storage, StorageRef):
        raise CheckpointRefused("a tensor in the checkpoint does not refer to a stored tensor record")
    if not (isinstance(size, (tuple, list)) and all(isinstance(n, int) and 0 <= n < 2**40 for n in size)):
        raise CheckpointRefused("a tensor in the checkpoint has an invalid shape")
    return TensorMeta(storage=storage, shape=tuple(size))


def _rebuild_parameter(data, *args, **kwargs):
    return data


class _ScanUnpickler(pickle.Unpickler):
    """Reads the checkpoint's dict with inert stand-ins for every global it names."""

    def __init__(self, data: bytes):
        super().__init__(io.BytesIO(data))
        self.storages: dict[str, StorageRef] = {}

    def find_class(self, module: str, name: str):
        if module == "torch._utils" and name == "_rebuild_tensor_v2":
            return _rebuild_tensor
        if module == "torch._utils" and name == "_rebuild_parameter":
            return _rebuild_parameter
        if module == "collections" and name == "OrderedDict":
            return OrderedDict
        if module == "torch" and name.endswith("Storage"):
            return _StorageType(name)
        return type(f"inert.{module}.{name}"[:200], (_Inert,), {})

    def persistent_load(self, pid):
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage"):
            raise CheckpointRefused("the checkpoint refers to data this server does not read")
        _, storage_type, key, _location, numel = pid
        if not isinstance(storage_type, _StorageType) or not isinstance(key, str) or not isinstance(numel, int) or numel < 0:
            raise CheckpointRefused("the checkpoint has a malformed tensor storage record")
        size = _element_size(storage_type.name)
        if size is None:
            raise CheckpointRefused(f"the checkpoint uses an unknown tensor storage type {storage_type.name!r}")
        ref = StorageRef(key=key, type_name=storage_type.name, numel=numel, nbytes=numel * size)
        old = self.storages.setdefault(key, ref)
        if old != ref:
            raise CheckpointRefused(f"the checkpoint describes tensor storage {key!r} twice, differently")
        return ref


class CheckpointMeta(BaseModel):
    """What a vsearch agent checkpoint must hold; other keys (config, training state, ...) may follow."""

    model_config = ConfigDict(extra="allow", arbitrary_types_allowed=True)

    format: Literal["vsearch-agent"]
    version: Annotated[StrictInt, Field(ge=1, le=CHECKPOINT_VERSION)]
    kind: Literal[TRAINED_KINDS]  # type: ignore[valid-type]
    env: Literal[tuple(ENV_NAMES)]  # type: ignore[valid-type]
    grid: tuple[Annotated[StrictInt, Field(ge=2, le=64)], Annotated[StrictInt, Field(ge=2, le=64)]]
    arch: dict[Annotated[str, Field(max_length=64)], Any] = Field(max_length=64)
    state_dict: dict[Annotated[str, Field(max_length=256)], TensorMeta] = Field(min_length=1, max_length=1024)
    train_levels: StrictInt | None = None
    global_step: StrictInt = 0


@dataclass
class CheckedCheckpoint:
    meta: CheckpointMeta
    tensor_bytes: int
    parameters: int


def _describe(err: ValidationError) -> str:
    parts = []
    for e in err.errors()[:4]:
        loc = ".".join(str(x) for x in e.get("loc", ())) or "checkpoint"
        parts.append(f"{loc}: {e.get('msg', 'invalid')}")
    return "; ".join(parts)


def inspect_checkpoint(blob: bytes, *, tensor_limit: int) -> CheckedCheckpoint:
    """Check an uploaded `.pt` without loading it (see the module docstring); CheckpointRefused if unfit."""
    try:
        archive = zipfile.ZipFile(io.BytesIO(blob))
        records = archive.infolist()
    except (zipfile.BadZipFile, ValueError, OSError) as err:
        raise CheckpointRefused(f"this is not a torch checkpoint archive ({err})") from None
    if not records or len(records) > MAX_RECORDS:
        raise CheckpointRefused(f"the archive has {len(records)} records; a checkpoint has 1 to {MAX_RECORDS}")
    total = 0
    for r in records:
        if r.compress_type != zipfile.ZIP_STORED or r.file_size != r.compress_size:
            raise CheckpointRefused("the archive has compressed records; torch.save writes them uncompressed "
                                    "(a compressed checkpoint could expand far beyond its upload size)")
        total += r.file_size
    if total > len(blob):
        raise CheckpointRefused("the archive's records claim more bytes than the file holds")
    by_name = {r.filename: r for r in records}
    pickles = [r for r in records if r.filename.endswith("/data.pkl") or r.filename == "data.pkl"]
    if len(pickles) != 1:
        raise CheckpointRefused("the archive has no single data.pkl record (not written by torch.save)")
    prefix = pickles[0].filename[: -len("data.pkl")]
    if pickles[0].file_size > MAX_PICKLE_BYTES:
        raise CheckpointRefused(f"the checkpoint's metadata is over {MAX_PICKLE_BYTES} bytes")
    unpickler = _ScanUnpickler(archive.read(pickles[0]))
    try:
        payload = unpickler.load()
    except CheckpointRefused:
        raise
    except (Exception, RecursionError) as err:  # any malformed pickle is the uploader's problem
        raise CheckpointRefused(f"the checkpoint's metadata cannot be read ({type(err).__name__})") from None

    tensor_bytes = sum(s.nbytes for s in unpickler.storages.values())
    if tensor_bytes > tensor_limit:
        raise CheckpointRefused(f"the checkpoint's tensors take {tensor_bytes} bytes; the limit is {tensor_limit} "
                                "(a vsearch agent is a few MB)")
    for s in unpickler.storages.values():
        record = by_name.get(f"{prefix}data/{s.key}")
        if record is None or record.file_size != s.nbytes:
            raise CheckpointRefused(f"tensor storage {s.key!r} has no record of its declared size in the archive")

    if not isinstance(payload, dict):
        raise CheckpointRefused("the checkpoint is not a dict (not a vsearch agent checkpoint)")
    if payload.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointRefused(f"this is not a vsearch agent checkpoint (no {CHECKPOINT_FORMAT!r} format tag)")
    try:
        meta = CheckpointMeta.model_validate({k: v for k, v in payload.items() if isinstance(k, str)})
    except ValidationError as err:
        raise CheckpointRefused(f"invalid checkpoint metadata: {_describe(err)}") from None
    parameters = _check_architecture(meta, tensor_limit)
    return CheckedCheckpoint(meta=meta, tensor_bytes=tensor_bytes, parameters=parameters)


# what building a network from an uploaded arch, or fitting uploaded shapes to it, raises when the
# upload is wrong (odd sizes, missing or extra keys); anything else is a bug and stays a 500
ARCH_ERRORS = (SpecError, TypeError, ValueError, KeyError, RuntimeError, AttributeError, IndexError, OverflowError)


def _check_architecture(meta: CheckpointMeta, tensor_limit: int) -> int:
    """Build the described network on the meta device and compare its shapes to the state dict."""
    import torch

    from vsearch_core.agents.actor_critic import ActorCritic

    try:
        with torch.device("meta"):
            model = ActorCritic(meta.kind, tuple(meta.grid), dict(meta.arch))
        expected = list(model.state_dict())
        nbytes = sum(v.numel() * 4 for v in model.state_dict().values())
    except ARCH_ERRORS as err:  # an arch the agent code rejects
        raise CheckpointRefused(f"the checkpoint's arch does not build a {meta.kind} agent ({type(err).__name__}: "
                                f"{str(err)[:200]})") from None
    if nbytes > tensor_limit:
        raise CheckpointRefused(f"the described {meta.kind} agent would take {nbytes} bytes; the limit is {tensor_limit}")
    try:  # the module's own loading rules (its key renames included), on shapes only
        with torch.device("meta"):
            fake = {k: torch.empty(v.shape) for k, v in meta.state_dict.items()}
        model.load_state_dict(fake, strict=True, assign=True)
    except ARCH_ERRORS as err:
        raise CheckpointRefused(f"the weights do not fit the {meta.kind} architecture {dict(meta.arch)}: "
                                f"{str(err)[:300]}") from None
    return len(expected)

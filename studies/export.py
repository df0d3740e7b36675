"""CSV and JSON exports of a study's tables (participants, episodes, steps, events)."""

from __future__ import annotations

import csv
import io
import json
from datetime import datetime
from pathlib import Path
from typing import Any, Iterable, Mapping

TABLES = ("participants", "episodes", "steps", "events")

COLUMNS: dict[str, list[str]] = {
    "participants": [
        "participant_id", "pid", "study", "phase", "order_seed", "practice_order", "trial_order",
        "created_at", "consent_at", "instructions_at", "trials_done_at", "completed_at", "completion_code", "answers",
    ],
    "episodes": [
        "episode_id", "participant_id", "kind", "index", "env", "grid", "level", "start", "target_cells",
        "steps", "found", "num_targets", "success", "truncated", "shortest", "spl", "created_at", "finished_at",
    ],
    "steps": [
        "episode_id", "participant_id", "seq", "action", "row", "col", "reward", "found_now", "found",
        "terminated", "truncated", "server_ts", "client_ts",
    ],
    "events": ["participant_id", "episode_id", "type", "client_ts", "server_ts", "detail"],
}


def _plain(value: Any) -> Any:
    if isinstance(value, datetime):
        return value.isoformat()
    return value


def _cell(value: Any) -> Any:
    value = _plain(value)
    if isinstance(value, (list, dict, tuple)):
        return json.dumps(value, separators=(",", ":"))
    if value is None:
        return ""
    return value


def to_csv(table: str, rows: Iterable[Mapping[str, Any]]) -> str:
    """One table as CSV with a fixed header; nested values become compact JSON."""
    if table not in COLUMNS:
        raise ValueError(f"unknown table {table!r}; choose one of {', '.join(TABLES)}")
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS[table], extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _cell(row.get(k)) for k in COLUMNS[table]})
    return buf.getvalue()


def to_json(tables: Mapping[str, Iterable[Mapping[str, Any]]], **meta: Any) -> str:
    out = dict(meta)
    for name, rows in tables.items():
        out[name] = [{k: _plain(v) for k, v in row.items()} for row in rows]
    return json.dumps(out, indent=1, default=str)


def write_export(out_dir: Path, slug: str, tables: Mapping[str, list[Mapping[str, Any]]], fmt: str) -> list[Path]:
    """Write `<slug>.json` or one `<slug>-<table>.csv` per table into out_dir; returns the paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    if fmt == "json":
        path = out_dir / f"{slug}.json"
        path.write_text(to_json(tables, study=slug))
        return [path]
    paths = []
    for name in TABLES:
        path = out_dir / f"{slug}-{name}.csv"
        path.write_text(to_csv(name, tables.get(name, [])))
        paths.append(path)
    return paths

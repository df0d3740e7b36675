"""Server settings: one pydantic-settings object, read from VSEARCH_* environment variables."""

from __future__ import annotations

from pathlib import Path

from pydantic_settings import BaseSettings, SettingsConfigDict
from sqlalchemy.engine import make_url


class Settings(BaseSettings):
    """Everything the server reads from its environment (prefix `VSEARCH_`)."""

    model_config = SettingsConfigDict(env_prefix="VSEARCH_", extra="ignore")

    database_url: str = "sqlite:///./vsearch.db"
    """Any SQLAlchemy URL; the default is an embedded SQLite file in WAL mode."""
    admin_token: str | None = None
    """Bearer token of the admin endpoints; generated once and stored in the database if unset."""
    data_dir: Path | None = None
    """Where uploaded checkpoints are kept; defaults to `<db file>.data/` beside an SQLite file."""
    runs_dir: Path = Path("runs")
    """Training logs; learning-curve PNGs found here are listed by /api/results."""
    json_body_limit: int = 64 * 1024
    """Largest accepted JSON request body, in bytes."""
    upload_limit: int = 16 * 1024 * 1024
    """Largest accepted checkpoint upload, in bytes."""
    live_episodes: int = 128
    """How many live episode engines stay in memory (LRU); evicted ones are rebuilt from their steps."""
    sqlite_synchronous: str = "NORMAL"
    """SQLite `synchronous` pragma. In WAL mode NORMAL keeps every committed step through a process
    crash (kill -9) but may lose the last commits on power loss; FULL also survives power loss, at
    an fsync per step (about 3x slower per step here)."""
    threads: int = 8
    """Threads per worker that run request handlers (0: the framework's default of 40). Fewer
    threads contend less for the GIL: p95 step latency under load fell by about 3x with 8."""
    create_demo: bool = True
    """Create the `demo` study from studies/protocols/demo.toml on first start."""
    resume_jobs: bool = True
    """On start, re-run evaluation jobs a previous process left unfinished (else mark them failed)."""
    jobs_recovered: bool = False
    """Set by `vsearch serve --workers N`: the parent already dealt with unfinished jobs, so a worker
    only picks up queued ones (each job is claimed by exactly one worker)."""

    @property
    def is_sqlite(self) -> bool:
        return make_url(self.database_url).get_backend_name() == "sqlite"

    def resolved_data_dir(self) -> Path:
        if self.data_dir is not None:
            return Path(self.data_dir)
        url = make_url(self.database_url)
        if url.get_backend_name() == "sqlite" and url.database and url.database != ":memory:":
            return Path(url.database + ".data")
        return Path("vsearch-data")

"""Server settings: one pydantic-settings object, read from VSEARCH_* environment variables."""

from __future__ import annotations

from pathlib import Path

from pydantic_settings import BaseSettings, SettingsConfigDict
from sqlalchemy.engine import make_url

from vsearch_core.cli import DEFAULT_DB_URL


class Settings(BaseSettings):
    """Everything the server reads from its environment (prefix `VSEARCH_`)."""

    model_config = SettingsConfigDict(env_prefix="VSEARCH_", extra="ignore")

    database_url: str = DEFAULT_DB_URL
    """Any SQLAlchemy URL; the default is an embedded SQLite file in WAL mode."""
    admin_token: str | None = None
    """Bearer token of the admin endpoints; generated once and stored in the database if unset."""
    admin_session_idle_s: int = 2 * 3600
    """An /admin login ends after this many seconds without a request."""
    admin_session_max_s: int = 12 * 3600
    """An /admin login ends this many seconds after it began, however busy."""
    admin_logins_per_client_per_minute: int = 10
    """Admin token attempts (an /admin login, or a bearer token this worker has not verified yet) one
    client address may make per minute; 429 + Retry-After beyond. Each costs an scrypt."""
    admin_logins_per_minute: int = 60
    """Admin token attempts per minute from all clients together, for the whole server (both throttles are
    counted in the database, so they hold with any number of workers)."""
    data_dir: Path | None = None
    """Where uploaded checkpoints are kept; defaults to `<db file>.data/` beside an SQLite file."""
    runs_dir: Path = Path("runs")
    """Training logs; learning-curve PNGs found here are listed by /api/results."""
    json_body_limit: int = 64 * 1024
    """Largest accepted JSON request body, in bytes."""
    upload_limit: int = 16 * 1024 * 1024
    """Largest accepted checkpoint upload, in bytes."""
    live_episodes: int = 1024
    """How many live episode engines stay in memory per worker (LRU); evicted ones are rebuilt from
    their steps, at a scene generation and a replay per key press while the study is too big for it."""
    max_requests: int = 512
    """Requests in progress at once per worker (idle connections not counted); 503 + Retry-After beyond.
    `vsearch serve --limit-concurrency` sets it."""
    requests_per_second: float = 100.0
    """Requests one client (IP address) may make per second, in bursts of twice that, before any work is
    done for them (429 + Retry-After beyond; the admin token is exempt; 0 turns it off). A person at the
    keyboard makes two (a step and its view) per key press. Counted in a file in the data dir that all
    workers share (server.core.shared_buckets)."""
    refusal_delay_s: float = 1.0
    """A request refused by the request rate above, or by a quota this worker already knows the client has spent
    (anonymous episodes), waits this long for its 429 at most (never longer than its Retry-After; 0: answered
    at once). A flood that ignores Retry-After then sends about a request a second per connection: 40
    connections from one address refused as fast as possible took the participants' step p95 to 4.3 times
    its baseline on one worker."""
    body_timeout: float = 30.0
    """Seconds a request body may take to arrive (a 16 MB upload on a slow link included); 408 beyond."""
    live_bytes: int = 1024 * 1024 * 1024
    """Memory the live engines of one worker may take, in bytes (a 10x10 gaussian engine counts about
    5 MB, a 32x32 one about 50 MB); the least recently used are evicted first. The default holds about
    200 playing participants per worker: at 256 MB, 150 players on two workers evicted each other's
    engines on every key press and the server fell to a few steps per second."""
    live_participant_share: float = 0.5
    """Share of `live_bytes` (and of `live_episodes`) kept for participants' engines: anonymous API episodes
    may fill only the rest, are evicted first, and never evict a participant's active engine."""
    live_active_s: float = 600.0
    """A participant's engine used within this many seconds (and not finished) is active: never evicted."""
    public_grid_max: int = 20
    """Largest grid side an anonymous client may ask for; larger grids (up to 32) need the admin token."""
    episodes_per_minute: int = 60
    """Episodes one client (IP address) may create per minute without the admin token (429 beyond); counted
    in the database, so it holds across `--workers N`."""
    free_grid_max: int = 10
    """Anonymous episodes on grids up to this side cost only the episode quota; larger ones (up to
    `public_grid_max`) also spend `big_episode_bytes_per_minute`."""
    big_episode_bytes_per_minute: int = 256 * 1024 * 1024
    """Live-engine bytes one client (IP address) may start per minute in anonymous episodes above
    `free_grid_max` (a 20x20 engine counts about 19 MB, so about 13 a minute; 429 beyond; admin exempt)."""
    anonymous_builds: int = 1
    """Anonymous episodes whose engines (scene and all) one worker builds at once; others wait their turn
    without a request thread, so participants' requests always find one."""
    agent_workers: int = 2
    """Processes that play agent episodes and evaluations, each with one torch thread and a lower CPU
    priority than the request threads, so that steps never wait behind agent inference."""
    agent_prewarm: bool = False
    """Start the agent processes when the server starts (`vsearch serve` does) instead of on first use."""
    agent_queue: int = 4
    agent_wait_s: float = 1.0
    """How long `POST /api/episodes` with an agent waits for the episode to end. One that plays on
    is answered 202 with a play to poll (`GET /api/episodes/plays/{id}`), so no request waits for
    seconds (a spatial agent's 1000-step episode takes several)."""
    """Agent episodes one worker accepts at once (playing or waiting for a process); 503 beyond."""
    agent_nice: int = 10
    """How much lower (os.nice) the agent processes run than the server."""
    policy_cache: int = 8
    scene_cache: int = 16
    """Level scenes each worker keeps for replay and example pages (LRU; a camera level's panorama
    takes about a second to render, and a scene holds a few MB)."""
    example_view_cache: int = 32
    """Studies' example-view pairs (two small PNGs each) each worker keeps (LRU)."""
    """Loaded policies each agent process keeps (LRU), so a checkpoint is loaded once, not per play."""
    evaluation_queue: int = 16
    """Queued anonymous evaluation jobs beyond which anonymous submissions get 503 + Retry-After (the admin's
    and studies' jobs have a lane of their own, never behind anonymous ones, and do not count)."""
    evaluations_per_client: int = 2
    """Unfinished evaluation jobs one anonymous client may have at once (429 beyond); admin is exempt."""
    evaluation_max_runs: int = 300
    """Episodes x runs of one anonymous evaluation at most (422 beyond; the test protocol's 100 x 3 fits)."""
    agent_jobs_per_process: int = 20
    """Evaluation jobs an agent process pool runs before its processes are replaced by fresh ones (0: never),
    so memory a job's Python heap kept is given back."""
    agent_max_rss: int = 1536 * 1024 * 1024
    """An agent process holding more than this many bytes after a job has its pool replaced (0: never checked):
    one process of the old server reached 2.7 GB after a flood of anonymous evaluations."""
    joins_per_client_per_minute: int = 120
    """Joins one client (IP address) may make per minute, across studies (429 + Retry-After beyond): a bound on
    abuse only, well above a lab room of 30 computers behind one address. A join holds no place (consent takes
    one), so junk joins cannot fill a study, and no per-study cap lets them lock real participants out."""
    events_per_participant: int = 20_000
    """Browser events stored per participant at most (429 beyond)."""
    checkpoint_tensor_limit: int = 32 * 1024 * 1024
    """Largest total tensor size of an uploaded checkpoint, read from its archive before loading.
    A shipped policy holds about 2.5 MB of tensors, a full training checkpoint about 14 MB."""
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

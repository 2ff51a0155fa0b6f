"""``alignav serve`` (API + in-process job consumers) and ``alignav worker`` (consumers only)."""

from __future__ import annotations

import os
import secrets
import sys
import threading
from pathlib import Path

from pydantic import ValidationError

from models.errors import AlignavError

from .settings import Settings

WS_MAX_BYTES = 16 << 20  # frames over 8 MiB are refused with a message; far larger ones close the socket


def load_settings(**overrides) -> Settings:
    """Environment + CLI overrides, validated; a bad value is one clear line, not a traceback."""
    try:
        return Settings(**{k: v for k, v in overrides.items() if v is not None})
    except ValidationError as err:
        problems = "; ".join(f"{'.'.join(str(x) for x in e['loc']) or 'settings'}: {e['msg']}" for e in err.errors())
        raise AlignavError(f"invalid settings: {problems}") from None


def ensure_tokens(settings: Settings) -> Settings:
    """With no ALIGNAV_TOKENS, make (once) an admin token in DATA_DIR/admin.token and use it."""
    if settings.tokens:
        return settings
    path = Path(settings.data_dir) / "admin.token"
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists():
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(secrets.token_urlsafe(24))
    token = path.read_text().strip()
    print(f"ALIGNAV_TOKENS is not set: using the admin token in {path}", file=sys.stderr)
    return settings.model_copy(update={"tokens": f"admin:{token}"})


def serve(host: str, port: int, **overrides) -> int:
    import uvicorn

    from .app import create_app
    settings = ensure_tokens(load_settings(**overrides))
    app = create_app(settings)
    print(f"alignav API on http://{host}:{port} (docs: /docs), data in {settings.data_dir}, "
          f"{settings.workers} in-process worker(s), queue {settings.queue_url or 'sqlite (embedded)'}", flush=True)
    uvicorn.run(app, host=host, port=port, log_level="warning", ws_max_size=WS_MAX_BYTES)
    return 0


def worker(threads: int, **overrides) -> int:
    from workers.queue import JobQueue, start_reaper

    from .app import make_service
    settings = load_settings(**overrides)
    service = make_service(settings)
    queue = JobQueue(service, settings.queue_url)
    start_reaper(service, threading.Event())
    print(f"alignav worker {queue.worker_name}: {threads} thread(s), queue {settings.queue_url or 'sqlite (embedded)'}, "
          f"data in {settings.data_dir}", flush=True)
    queue.run_consumer(threads)
    return 0

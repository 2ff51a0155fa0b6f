"""``alignav serve`` (API + in-process job consumers) and ``alignav worker`` (consumers only)."""

from __future__ import annotations

import logging
import os
import secrets
import threading
from pathlib import Path

from pydantic import ValidationError

from alignav.models.errors import AlignavError

from .settings import Settings

log = logging.getLogger(__name__)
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
    log.warning("ALIGNAV_TOKENS is not set: using the admin token in %s", path)
    return settings.model_copy(update={"tokens": f"admin:{token}"})


def serve(host: str, port: int, **overrides) -> int:
    settings = ensure_tokens(load_settings(**overrides))  # a bad setting stops it before the app (torch) loads
    import uvicorn

    from .app import create_app
    from .connections import with_header_timeout
    app = create_app(settings)
    log.info("alignav API on http://%s:%d (docs: /docs), data in %s, %d in-process worker(s), queue %s", host, port,
             settings.data_dir, settings.workers, settings.queue_url or "sqlite (embedded)")
    uvicorn.run(app, host=host, port=port, log_level="warning", ws_max_size=WS_MAX_BYTES,
                http=with_header_timeout(settings.header_timeout_s))
    return 0


def worker(threads: int, **overrides) -> int:
    settings = load_settings(**overrides)  # as serve: a bad setting stops it before the service loads
    from alignav.workers.queue import JobQueue, start_reaper

    from .app import make_service
    service = make_service(settings)
    queue = JobQueue(service, settings.queue_url)
    start_reaper(service, threading.Event())
    log.info("alignav worker %s: %d thread(s), queue %s, data in %s", queue.worker_name, threads,
             settings.queue_url or "sqlite (embedded)", settings.data_dir)
    queue.run_consumer(threads)
    return 0

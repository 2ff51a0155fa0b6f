"""The artifact store: immutable directories, each written under a temporary name and renamed when whole.

Layout under the root: ``recordings/ID/``, ``datasets/ID/``, ``models/ID/``, ``utilities/MODEL/rREV/``,
``demonstrations/ID/``, ``policies/ID/`` (VOILA), ``social_datasets/ID/``, ``social_planners/ID/``, and ``work/``
for what is not an artifact yet (uploads being received, a training run's checkpoints).
A reader never sees a half-written artifact: the rename is the commit. Several machines may share the
root (NFS or any POSIX file system with atomic rename).
"""

from __future__ import annotations

import logging
import os
import shutil
import socket
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

log = logging.getLogger(__name__)

KINDS = ("recordings", "datasets", "models", "utilities", "demonstrations", "policies", "social_datasets",
         "social_planners")
FOREIGN_UPLOAD_MAX_AGE_S = 24 * 3600.0  # another machine's upload file this old is gone with its process
RECORDING_WRITE_MAX_S = 600.0  # storing an uploaded recording takes less (it is copied and indexed once)


def _remove(p: Path) -> None:
    shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class ArtifactStore:
    def __init__(self, root: str | Path):
        self.root = Path(root)
        for kind in KINDS + ("work",):
            (self.root / kind).mkdir(parents=True, exist_ok=True)

    def path(self, kind: str, key: str) -> Path:
        if kind not in KINDS:
            raise ValueError(f"unknown artifact kind {kind!r}")
        return self.root / kind / key

    def work_dir(self, kind: str, key: str) -> Path:
        """Scratch space a job keeps between attempts (checkpoints); removed when the job ends."""
        return self.root / "work" / f"{kind}-{key.replace('/', '-')}"

    def temp_file(self, suffix: str = "") -> Path:
        """A scratch file for an upload being received, named by this host and process, so that a sweep
        (``sweep_work``) can tell one whose process died (SIGKILL mid-upload) from one still being written."""
        return self.root / "work" / f"upload-{socket.gethostname()}-{os.getpid()}-{uuid.uuid4().hex}{suffix}"

    def remove_work(self, key: str) -> list[str]:
        """Remove everything under ``work/`` that belongs to ``key`` (a dataset's or model's ID): its job's
        scratch directory and any half-written artifact. Returns the names removed."""
        gone = []
        for p in (self.root / "work").iterdir():
            if not p.name.startswith("upload-") and key in p.name:
                _remove(p)
                gone.append(p.name)
        return gone

    def sweep_work(self, live_keys: set[str]) -> list[str]:
        """Remove from ``work/`` what nothing alive owns (at start, after a crash): upload files of a dead
        process of this host (or of another host's, a day old), and scratch directories whose name carries
        none of ``live_keys`` (the targets of queued and running jobs, whose checkpoints must survive).
        Returns the names removed."""
        host, gone = socket.gethostname(), []
        for p in (self.root / "work").iterdir():
            if p.name.startswith("upload-"):
                owner = p.name[len("upload-"):].rsplit("-", 2)
                if len(owner) == 3 and owner[0] == host and owner[1].isdigit():
                    if _pid_alive(int(owner[1])):
                        continue
                elif time.time() - p.stat().st_mtime < FOREIGN_UPLOAD_MAX_AGE_S:
                    continue
            elif any(key in p.name for key in live_keys):
                continue
            elif p.name.startswith("tmp-recordings-") and time.time() - p.stat().st_mtime < RECORDING_WRITE_MAX_S:
                continue  # a recording is written by a request, not a job: another server may be storing it
            _remove(p)
            gone.append(p.name)
        if gone:
            log.info("swept %d leftover(s) from %s: %s", len(gone), self.root / "work", ", ".join(sorted(gone)[:10]))
        return gone

    @contextmanager
    def writing(self, kind: str, key: str) -> Iterator[Path]:
        """A fresh temporary directory, renamed to the artifact's path on success, removed on failure."""
        final = self.path(kind, key)
        if final.exists():
            raise FileExistsError(f"artifact {kind}/{key} exists already: artifacts are immutable")
        tmp = self.root / "work" / f"tmp-{kind}-{key.replace('/', '-')}-{uuid.uuid4().hex[:8]}"
        tmp.mkdir(parents=True)
        try:
            yield tmp
            final.parent.mkdir(parents=True, exist_ok=True)
            os.replace(tmp, final)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise

    def commit_dir(self, src: Path, kind: str, key: str) -> Path:
        """Move a finished directory (built elsewhere under ``work/``) into place in one rename."""
        final = self.path(kind, key)
        if final.exists():
            raise FileExistsError(f"artifact {kind}/{key} exists already: artifacts are immutable")
        final.parent.mkdir(parents=True, exist_ok=True)
        os.replace(src, final)
        return final

    def listing(self) -> dict[str, tuple[int, int]]:
        """Every file of every artifact: relative path -> (size, mtime ns). For checks that nothing changed."""
        out = {}
        for kind in KINDS:
            for p in sorted((self.root / kind).rglob("*")):
                if p.is_file():
                    st = p.stat()
                    out[str(p.relative_to(self.root))] = (st.st_size, st.st_mtime_ns)
        return out

"""The artifact store: immutable directories, each written under a temporary name and renamed when whole.

Layout under the root: ``recordings/ID/``, ``datasets/ID/``, ``models/ID/``, ``utilities/MODEL/rREV/``,
and ``work/`` for what is not an artifact yet (uploads being received, a training run's checkpoints).
A reader never sees a half-written artifact: the rename is the commit. Several machines may share the
root (NFS or any POSIX file system with atomic rename).
"""

from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

KINDS = ("recordings", "datasets", "models", "utilities")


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
        return self.root / "work" / f"upload-{uuid.uuid4().hex}{suffix}"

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

"""Shared fixtures: the repository's paths, one short simulated recording reused by many tests, and one service
data directory with a model made from it and deployed, which HTTP-level tests copy and serve."""

from __future__ import annotations

import copy
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


def shared_data(*parts: str) -> Path:
    """A file or folder of ``../shared/data`` (the real bags, walkers and proprioception beside the repository);
    the test is skipped, saying where it looked, in a clone that does not have it there."""
    path = SHARED.joinpath("data", *parts)
    if not path.exists():
        pytest.skip(f"{path} is not here: the shared data is not beside the repository")
    return path
# Adaptations in tests train briefly: they check the job's structure; how well PATERN extrapolates is
# measured by `alignav bench patern` at the defaults (600 steps each).
SMALL_PATERN = {"ALIGNAV_PATERN_VISUAL_STEPS": 20, "ALIGNAV_PATERN_PROPRIO_STEPS": 150}


def run_cli(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run ``alignav ARGS`` in a fresh interpreter, as a user would."""
    return subprocess.run([sys.executable, "-m", "alignav", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout)


def cli_process(*args: str) -> subprocess.Popen:
    """Start ``alignav ARGS`` in a fresh interpreter and return at once (``communicate`` waits for it)."""
    return subprocess.Popen([sys.executable, "-m", "alignav", *args], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


@pytest.fixture(scope="session")
def short_bag(tmp_path_factory) -> Path:
    """16 s of exploration in the collection world (seed 3), recorded through the CLI: one MCAP file, short.mcap."""
    out = tmp_path_factory.mktemp("rec") / "short.mcap"
    r = run_cli("sim", "record", "--world", "collection", "--duration", "16", "--seed", "3", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture(scope="session")
def short_dataset(short_bag, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ds") / "ds"
    r = run_cli("dataset", "build", str(short_bag), "--profile", "husky-sim", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture(scope="session")
def deployed_data(short_bag, tmp_path_factory) -> tuple[Path, dict]:
    """A data directory in which a real ``alignav serve`` took ``short_bag`` through the whole API
    (``bench.live.run_pipeline``: upload, dataset, a 3-epoch STERLING model, a ranking in cluster-id order,
    deployment), and that server's answers; then one costmap of the recording's own frame, so the server
    measured its serving paths (``serving-speeds.json``, which the copies inherit as a restarted server
    would). Made once per session; tests serve a copy (``serve_copy``)."""
    from alignav.bench.live import Server, auth, run_pipeline
    data = tmp_path_factory.mktemp("deployed") / "data"
    srv = Server(data, workers=1)
    try:
        pipeline = run_pipeline(srv, short_bag, epochs=3)
        frame = srv.client.get(f"/v1/recordings/{pipeline['recording']['id']}/frame", headers=auth("robot"))
        r = srv.client.post("/v1/costmap", content=frame.content, headers=auth("robot") | {"content-type": "image/jpeg"})
        assert r.status_code == 200, r.text
    finally:
        srv.stop()  # a clean stop: the sqlite database is whole on disk before it is copied
    return data, pipeline


NEW_GROUND_RECORDING = ("sim", "record", "--world", "patern_pebble", "--duration", "20", "--seed", "6", "--quiet")
NEW_GROUND_KEY = pytest.StashKey[tuple[subprocess.Popen, Path]]()


def pytest_collection_finish(session: pytest.Session) -> None:
    """Where a collected test needs ``new_ground_bag``, its recording starts now, in the background: it takes
    the core that the tests before it leave idle (they run one at a time) instead of holding up the first
    test that needs it."""
    if any("new_ground_bag" in getattr(item, "fixturenames", ()) for item in session.items):
        out = Path(tempfile.mkdtemp(prefix="alignav-test-pebble-")) / "pebble.mcap"
        session.config.stash[NEW_GROUND_KEY] = (cli_process(*NEW_GROUND_RECORDING, "--out", str(out)), out)


def pytest_sessionfinish(session: pytest.Session) -> None:
    started = session.config.stash.get(NEW_GROUND_KEY, None)
    if started is not None:
        started[0].kill()  # a session cut short (-x, Ctrl-C) leaves no recorder behind
        started[0].communicate()
        shutil.rmtree(started[1].parent, ignore_errors=True)


@pytest.fixture(scope="session")
def new_ground_bag(request, tmp_path_factory) -> Path:
    """20 s in ``patern_pebble`` (seed 6): pebble pavement, which the deployed model never saw, beside cement,
    grass and marble rocks. Recorded from the session's start (``pytest_collection_finish``)."""
    started = request.config.stash.get(NEW_GROUND_KEY, None)
    if started is None:  # asked for without being collected (getfixturevalue): record it now
        out = tmp_path_factory.mktemp("rec") / "pebble.mcap"
        r = run_cli(*NEW_GROUND_RECORDING, "--out", str(out))
        assert r.returncode == 0, r.stderr
        return out
    process, out = started
    _, err = process.communicate(timeout=600)
    assert process.returncode == 0, err
    return out


@pytest.fixture(scope="session")
def adapted_data(deployed_data, new_ground_bag, tmp_path_factory) -> tuple[Path, dict]:
    """``deployed_data`` where ``new_ground_bag`` was uploaded and adapted (PATERN, ``SMALL_PATERN``) at a
    threshold nothing lies within, so every new feel cluster waits for the operator; nothing more deployed.
    ``pipeline["adaptation"]`` holds the recording's id and the adapted model's."""
    from alignav.bench.live import auth
    data = tmp_path_factory.mktemp("adapted") / "data"
    srv = serve_copy(deployed_data, data, **SMALL_PATERN)
    try:
        r = srv.client.post("/v1/recordings?name=new-ground", content=new_ground_bag.read_bytes(),
                            headers=auth("robot") | {"content-type": "application/octet-stream"})
        assert r.status_code == 201, r.text
        recording = r.json()["id"]
        r = srv.client.post(f"/v1/models/{srv.pipeline['model']['id']}/adaptations",
                            json={"recording_ids": [recording], "threshold": 1e-6}, headers=auth("operator"))
        assert r.status_code == 202, r.text
        job = srv.wait_job(r.json()["job_id"], timeout=600)
        assert job["state"] == "succeeded", job["message"]
        pipeline = srv.pipeline | {"adaptation": {"recording_id": recording, "model_id": r.json()["id"],
                                                  "job": job, "threshold": 1e-6}}
    finally:
        srv.stop()
    return data, pipeline


def serve_copy(deployed_data: tuple[Path, dict], data_dir: Path, **env):
    """A new server on a copy of ``deployed_data``: a service whose model is already deployed, as after a
    restart. Its ``pipeline`` holds the answers that made it; what a test changes stays in its copy."""
    from alignav.bench.live import Server
    source, pipeline = deployed_data
    shutil.copytree(source, data_dir)
    srv = Server(data_dir, workers=1, **env)
    srv.pipeline = copy.deepcopy(pipeline)
    return srv


def _postgres_bin() -> Path | None:
    """The newest Debian PostgreSQL's bin directory (``/usr/lib/postgresql/N/bin``), None if not installed."""
    found = sorted(Path("/usr/lib/postgresql").glob("*/bin/initdb"), key=lambda p: int(p.parts[-3]) if p.parts[-3].isdigit() else 0)
    return found[-1].parent if found else None


@pytest.fixture(scope="session")
def postgres_url():
    """A real PostgreSQL server: ALIGNAV_TEST_POSTGRES_URL if set, else Debian's ``postgresql`` (installed by
    scripts/setup.sh) started for this session on a free loopback port, in a throwaway cluster (as the
    ``postgres`` user when the tests run as root: the server refuses to run as root). A database in it that
    tests may create databases from."""
    if os.environ.get("ALIGNAV_TEST_POSTGRES_URL"):
        yield os.environ["ALIGNAV_TEST_POSTGRES_URL"]
        return
    pytest.importorskip("psycopg", reason="PostgreSQL tests need psycopg (the [test] extra)")
    bindir = _postgres_bin()
    if bindir is None:
        pytest.skip("PostgreSQL is not installed (scripts/setup.sh installs Debian's postgresql)")
    from alignav.bench.live import free_port
    root = Path(tempfile.mkdtemp(prefix="alignav-test-pg-"))
    as_user: list[str] = []
    if os.geteuid() == 0:
        import pwd
        pg = pwd.getpwnam("postgres")
        os.chown(root, pg.pw_uid, pg.pw_gid)
        as_user = ["runuser", "-u", "postgres", "--"]
    data, port = root / "data", free_port()
    subprocess.run([*as_user, str(bindir / "initdb"), "-D", str(data), "-A", "trust", "-U", "postgres", "-E", "UTF8",
                    "--no-sync"], check=True, capture_output=True)
    options = f"-p {port} -k {root} -c listen_addresses=127.0.0.1 -c fsync=off -c full_page_writes=off"
    subprocess.run([*as_user, str(bindir / "pg_ctl"), "-D", str(data), "-l", str(root / "server.log"), "-w", "-o",
                    options, "start"], check=True, capture_output=True)
    try:
        yield f"postgresql+psycopg://postgres@127.0.0.1:{port}/postgres"
    finally:
        subprocess.run([*as_user, str(bindir / "pg_ctl"), "-D", str(data), "-m", "immediate", "stop"],
                       capture_output=True)
        shutil.rmtree(root, ignore_errors=True)


@pytest.fixture
def postgres_db(postgres_url):
    """The URL of a new, empty database on ``postgres_url``'s server, dropped afterwards."""
    import uuid

    from sqlalchemy import text
    from sqlalchemy.engine import make_url

    from alignav.store.db import make_engine
    name = f"alignav_test_{uuid.uuid4().hex[:8]}"
    admin = make_engine(postgres_url).execution_options(isolation_level="AUTOCOMMIT")
    with admin.connect() as c:
        c.execute(text(f"CREATE DATABASE {name}"))
    try:
        yield make_url(postgres_url).set(database=name).render_as_string(hide_password=False)
    finally:
        with admin.connect() as c:
            c.execute(text(f"DROP DATABASE {name} WITH (FORCE)"))
        admin.dispose()

"""How the encoder serves (paths measured and checked at load), what a stream reuses, and how cost queries
queue: ``models/serving.py``, ``models.costmap.StreamCellCosts`` and ``server/inference.py``."""

from __future__ import annotations

import asyncio
import threading

import numpy as np
import pytest
import torch

from alignav.models.config import SERVING_PATHS
from alignav.models.costmap import CostmapProjector, CostmapSpec, StreamCellCosts, terrain_cost_grid, to_world
from alignav.models.encoders import VisualEncoder, prepare_patches
from alignav.models.serving import MIN_COSINE, SpeedTable, available_paths, choose_serving
from alignav.server.inference import InferencePool
from alignav.sim.robot import husky_camera
from alignav.store.errors import Overloaded, Superseded


@pytest.fixture(scope="module")
def encoder_and_patches():
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    # Smooth random fields, not white noise: the int8 ranges are fitted to patches with texture statistics
    # like ground's (white noise would be a harsher test than any camera gives, and not the one that matters).
    base = rng.integers(0, 255, (64, 8, 8, 3)).astype(np.float32)
    patches = np.clip(np.kron(base, np.ones((1, 8, 8, 1))) + rng.normal(0, 12, (64, 64, 64, 3)), 0, 255).astype(np.uint8)
    return VisualEncoder().eval(), patches


@pytest.fixture(scope="module")
def measured(encoder_and_patches):
    """One load's measurement of every path (as the server's first load of an architecture does)."""
    visual, patches = encoder_and_patches
    speeds = SpeedTable()
    encoder, report = choose_serving(visual, patches, batch=16, speeds=speeds, check_all=True)
    return encoder, report, speeds


def test_auto_serves_the_fastest_path_that_keeps_the_representation(encoder_and_patches, measured):
    visual, patches = encoder_and_patches
    encoder, report, _ = measured
    paths = {p.name: p for p in report.paths}
    assert set(paths) == set(available_paths()) and "float32" in paths and set(paths) <= set(SERVING_PATHS)
    chosen = paths[report.chosen]
    assert chosen.cosine >= MIN_COSINE and not chosen.note
    servable = [p for p in paths.values() if not p.note]
    assert chosen.p50_ms == min(p.p50_ms for p in servable)  # the fastest of those that may serve
    for p in paths.values():  # every path left out says why, and a cosine below the bar is one reason
        assert bool(p.note) == (p.cosine is None or p.cosine < MIN_COSINE), p
    with torch.no_grad():
        x = prepare_patches(patches[:8])
        cos = torch.nn.functional.cosine_similarity(encoder(x), visual(x), dim=1)
    assert float(cos.min()) > 0.99
    assert report.reason.startswith("fastest of") and "median cosine" in report.reason


def test_a_path_whose_representation_drifts_does_not_serve(encoder_and_patches, measured):
    visual, patches = encoder_and_patches
    # A bar no int8 path reaches: only the float32 paths may serve (the timings of ``measured`` are reused).
    _, report = choose_serving(visual, patches, batch=16, speeds=measured[2], min_cosine=0.9999999)
    assert report.chosen in ("float32", "onnxruntime-float32")
    chosen = next(p for p in report.paths if p.name == report.chosen)
    for p in report.paths:
        if p.p50_ms < chosen.p50_ms:  # faster than the one that serves: tried first, and found to drift
            assert "median cosine" in p.note, p


def test_timings_are_measured_once_per_architecture_and_a_named_path_serves_as_asked(encoder_and_patches, measured):
    visual, patches = encoder_and_patches
    speeds = measured[2]
    assert len(speeds.timings) == 1 and "earlier" not in measured[1].reason
    other = VisualEncoder().eval()  # other weights, the same architecture
    _, second = choose_serving(other, patches, batch=16, speeds=speeds)
    assert "measured earlier on this machine" in second.reason and len(speeds.timings) == 1
    _, asked = choose_serving(visual, patches, path="float32")
    assert asked.chosen == "float32" and asked.reason == "asked for"
    _, none = choose_serving(visual, None)
    assert none.chosen == "float32" and "no calibration" in none.reason
    with pytest.raises(ValueError, match="not available"):
        choose_serving(visual, patches, path="int8-nonsense")


# ---------------------------------------------------------------------------------------------- stream reuse
@pytest.fixture(scope="module")
def projector() -> CostmapProjector:
    return CostmapProjector(husky_camera(), CostmapSpec())


def _ground_image(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.kron(rng.integers(0, 255, (30, 40, 3)), np.ones((16, 16, 1))).astype(np.uint8)  # 480 x 640


class CountingCost:
    """A stand-in cost of patches (their mean brightness), counting how many it was asked for."""

    def __init__(self):
        self.asked = 0

    def __call__(self, patches: np.ndarray) -> np.ndarray:
        self.asked += len(patches)
        return patches.reshape(len(patches), -1).mean(1) / 255.0


def test_a_stream_encodes_a_frame_in_full_once_then_only_what_it_has_not_costed(projector):
    cells, cost = StreamCellCosts(max_refresh=3), CountingCost()
    image = _ground_image()
    first, encoded = cells.cost_grid(projector, image, (0.0, 0.0, 0.0), cost, owner="m1")
    in_view = len(projector.visible_index)
    assert encoded == in_view == cost.asked
    np.testing.assert_array_equal(first, terrain_cost_grid(projector, image, CountingCost()))  # same as one frame
    again, encoded = cells.cost_grid(projector, image, (0.05, 0.0, 0.0), cost, owner="m1")  # 5 cm on: nothing new
    assert encoded == 0 and cost.asked == in_view
    assert np.array_equal(np.isfinite(again), np.isfinite(first))
    # A cell's reused cost is the one its world cell was costed at.
    centres = projector.spec.cell_centres().reshape(-1, 2)[projector.visible_index]
    keys = np.floor(to_world(centres, (0.05, 0.0, 0.0)) / cells.res).astype(int)
    assert all(again.ravel()[projector.visible_index][n] == np.float32(cells.cells[tuple(k)][0])
               for n, k in enumerate(keys))
    # 1.5 m on, the far cells are new and the near ones were costed from much further: both are encoded,
    # the refreshes at most ``max_refresh`` a frame (the rest on the frames after).
    known = set(cells.cells)
    ahead = np.floor(to_world(centres, (1.5, 0.0, 0.0)) / cells.res).astype(int)
    new = len({tuple(k) for k in ahead} - known)
    encoded = cells.cost_grid(projector, image, (1.5, 0.0, 0.0), cost, owner="m1")[1]
    assert 0 < new < encoded <= new + cells.max_refresh < in_view
    encoded = cells.cost_grid(projector, image, (1.5, 0.0, 0.0), cost, owner="m1")[1]
    assert 0 < encoded <= cells.max_refresh  # the deferred refreshes


def test_another_model_or_a_jump_of_the_pose_forgets_the_costs(projector):
    cells, cost = StreamCellCosts(), CountingCost()
    image = _ground_image()
    in_view = len(projector.visible_index)
    cells.cost_grid(projector, image, (0.0, 0.0, 0.0), cost, owner="m1")
    assert cells.cost_grid(projector, image, (0.0, 0.0, 0.0), cost, owner="m2")[1] == in_view  # a new deployment
    assert cells.cost_grid(projector, image, (10.0, 0.0, 0.0), cost, owner="m2")[1] == in_view  # odometry reset
    turned = cells.cost_grid(projector, image, (10.0, 0.0, np.pi / 2), cost, owner="m2")[1]  # other ground in view
    assert turned > in_view // 2


# ---------------------------------------------------------------------------------------------- the queue
async def _occupy(pool: InferencePool, value="a") -> tuple[asyncio.Task, threading.Event]:
    """A query that holds the pool's one lane until the returned event is set (running when this returns)."""
    started, release = threading.Event(), threading.Event()

    def hold():
        started.set()
        assert release.wait(10)
        return value
    task = asyncio.create_task(pool.run(hold))
    await asyncio.get_running_loop().run_in_executor(None, started.wait, 10)
    return task, release


def test_a_robots_newer_query_supersedes_its_waiting_one_and_past_the_limit_queries_are_refused():
    async def scenario():
        pool = InferencePool(lanes=1, cores=1, max_waiting=2)
        try:
            running, release = await _occupy(pool)
            older = asyncio.create_task(pool.run(lambda: "old", key="r1"))
            await asyncio.sleep(0)
            assert pool.waiting == 1 and pool.running == 1
            newer = asyncio.create_task(pool.run(lambda: "new", key="r1"))  # takes the older one's place
            other = asyncio.create_task(pool.run(lambda: "other", key="r2"))
            await asyncio.sleep(0.05)
            with pytest.raises(Superseded, match="r1"):
                await older
            assert pool.waiting == 2 and pool.dropped["superseded"] == 1
            with pytest.raises(Overloaded, match="2 cost queries are waiting"):
                await pool.run(lambda: "shed")
            release.set()
            assert (await running, await newer, await other) == ("a", "new", "other")
            assert pool.waiting == 0 and pool.running == 0 and pool.dropped["overloaded"] == 1
            # A stream's query is never shed: it holds one at a time and drops its own old frames.
            held, release2 = await _occupy(pool, 0)
            blocked = [held] + [asyncio.create_task(pool.run(lambda i=i: i)) for i in (1, 2)]
            await asyncio.sleep(0.05)
            assert pool.waiting == 2
            stream = asyncio.create_task(pool.run(lambda: "stream", sheddable=False))
            release2.set()
            assert await stream == "stream" and await asyncio.gather(*blocked) == [0, 1, 2]
        finally:
            pool.shutdown()
    asyncio.run(scenario())


def test_a_waiting_query_whose_client_left_is_not_run_and_frees_its_place():
    async def scenario():
        pool = InferencePool(lanes=1, cores=1, max_waiting=4)
        try:
            running, release = await _occupy(pool)
            ran = []
            gone = asyncio.create_task(pool.run(lambda: ran.append(1), key="r1"))
            await asyncio.sleep(0.01)
            gone.cancel()  # what the server does to a request whose client disconnected
            with pytest.raises(asyncio.CancelledError):
                await gone
            release.set()
            assert await running == "a"
            await asyncio.sleep(0.05)
            assert ran == [] and pool.waiting == 0 and pool.dropped["superseded"] == 0
        finally:
            pool.shutdown()
    asyncio.run(scenario())


# ---------------------------------------------------------------------------------------------- kept timings
def test_timings_kept_in_the_data_directory_are_reused_only_on_the_machine_that_measured_them(tmp_path, caplog):
    import json

    from alignav.store.machine import machine_fingerprint
    from alignav.store.service import Service
    path = tmp_path / "serving-speeds.json"
    entries = [{"arch": "VisualEncoder:stride2-4stage", "batch": 86, "p50_ms": {"float32": 40.0, "int8-x86": 12.0}}]
    path.write_text(json.dumps({"machine": machine_fingerprint(), "entries": entries}))
    assert Service(tmp_path).serving_speeds.timings == {("VisualEncoder:stride2-4stage", 86):
                                                        {"float32": 40.0, "int8-x86": 12.0}}
    path.write_text(json.dumps({"machine": "another-cpu", "entries": entries}))
    assert Service(tmp_path).serving_speeds.timings == {}  # another CPU's timings say nothing of this one
    path.write_text('{"machine": "' + machine_fingerprint() + '", "entries": [{"arch": 3}')  # cut off
    with caplog.at_level("WARNING"):
        assert Service(tmp_path).serving_speeds.timings == {}
    assert "unreadable" in caplog.text and "measured again" in caplog.text

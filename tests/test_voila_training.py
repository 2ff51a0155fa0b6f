"""VOILA's learning (workers/voila.py, sim/voila_env.py): the environment, the autoencoder state, SAC
checkpointed and resumed, the LiDAR variant, rollouts scored against the demo's true path. Tiny
configurations: these check behaviour and contracts; what VOILA learns is measured by ``bench voila``."""

import json

import numpy as np
import pytest
import torch

from alignav.models.actor import ActorNet
from alignav.models.drive import Controls, PolicyDriver, velocity_command
from alignav.models.errors import ModelError
from alignav.models.gaifo import TransitionDiscriminator, discriminator_loss, imitation_reward
from alignav.models.rae import (
    RaeConfig,
    RegularisedAutoencoder,
    encode_images,
    latent_term,
    prepare_images,
    reconstruction_term,
)
from alignav.models.voila import RewardSettings
from alignav.sim.demonstrate import demo_poses, render_demo
from alignav.sim.scene import Scene
from alignav.sim.voila_env import SCAN_BEAMS, EnvSettings, VoilaEnv, occupancy
from alignav.sim.worlds import parse_world
from alignav.workers.gaifo import GaifoConfig, train_gaifo
from alignav.workers.voila import VoilaConfig, demo_features, make_state_env, rollouts, train_voila

from .conftest import run_cli

CORRIDOR = {"name": "corridor", "size_m": [9, 4], "ground": "cement",
            "walls": [{"from": [0.2, 0.8], "to": [8.8, 0.8], "texture": "skimage:astronaut", "span_m": 1.0},
                      {"from": [0.2, 3.2], "to": [8.8, 3.2], "texture": "skimage:coffee", "span_m": 1.0},
                      {"from": [8.8, 0.8], "to": [8.8, 3.2], "texture": "skimage:rocket"}],
            "obstacles": [{"kind": "box", "center": [4.5, 3.15], "size": [1.0, 0.04, 1.0], "elevation_m": 0.6,
                           "texture": "skimage:chelsea"}],
            "start": {"center": [1.0, 2.0], "radius_m": 0.1, "yaw_deg": 0}, "route": [[1.0, 2.0], [6.5, 2.0]]}
TINY = VoilaConfig(steps=60, random_frames=40, learning_starts=20, batch_size=32, checkpoint_every=20, camera=(160, 120),
                   rae=RaeConfig(epochs=1, batch_size=16))


@pytest.fixture(scope="module")
def corridor():
    spec = parse_world(CORRIDOR)
    poses = demo_poses(spec, "robot", seed=0)
    with Scene(spec, seed=0, renderer="tiny") as scene:
        frames = list(render_demo(scene, "robot", poses))
    return spec, frames, poses[:, 1:3]


def test_the_environment_drives_by_changes_of_throttle_and_steering_and_stops_at_walls(corridor):
    spec, frames, _ = corridor
    env = VoilaEnv(spec, demo_features(frames), reward=RewardSettings(min_matches=0), seed=0)
    try:
        obs, info = env.reset(seed=0)
        assert obs["image"].shape == (240, 320, 3) and obs["scan"].shape == (SCAN_BEAMS,)
        assert np.linalg.norm(info["pose"][:2] - [1.0, 2.0]) <= 0.31 and info["frame"] <= 3
        # The side walls 2.4 m apart (less their thickness): the beams to the right and left see them.
        assert abs(obs["scan"][SCAN_BEAMS // 4] + obs["scan"][3 * SCAN_BEAMS // 4] - 2.25) < 0.15
        start = info["pose"].copy()
        _, r, done, _, info = env.step([0.0, -1.0])  # the throttle cannot go below its least: the base rolls on
        assert obs["action"].tolist() == [0.0, 0.25] and env.control.throttle == 0.25 and not done
        assert np.linalg.norm(info["pose"][:2] - start[:2]) == pytest.approx(0.25 * 0.8 * 0.1, abs=1e-6)
        env.step([0.0, 1.0])
        assert env.control.throttle == 0.5
        for _ in range(200):  # full throttle, hard left: into the north wall
            _, r, done, _, info = env.step([1.0, 1.0])
            if done:
                break
        assert done and info["collided"] and info["reason"] == "collision" and r == -10.0
        assert info["pose"][1] < 3.2 - 0.2  # stopped short of the wall, not through it
    finally:
        env.close()
    grid = occupancy(spec)
    assert grid[int(0.8 / 0.05), int(4 / 0.05)] and not grid[int(2.0 / 0.05), int(4 / 0.05)]
    assert not grid[int(3.05 / 0.05), int(4.5 / 0.05)]  # a poster 0.6 m up hangs above the base


def test_the_autoencoder_terms_and_shapes():
    model = RegularisedAutoencoder(latent_dim=16)
    x = prepare_images(np.random.default_rng(0).integers(0, 255, (4, 240, 320, 3), dtype=np.uint8))
    z = model.encode(x).detach()
    assert x.shape == (4, 3, 48, 64) and z.shape == (4, 16) and model.decode(z).shape == x.shape
    assert float(reconstruction_term(x, x)) == 0.0
    assert float(latent_term(z)) == pytest.approx(0.5 * float((z ** 2).sum(1).mean()))


def test_voila_trains_is_killed_resumes_and_its_policy_drives(tmp_path, corridor):
    spec, frames, true_path = corridor
    out = tmp_path / "policy"
    partial = train_voila([(spec, frames)], out, TINY, progress=False, stop_after_steps=30)
    assert partial.name == "policy.partial" and (partial / "checkpoint.zip").exists() and (partial / "rae.pt").exists()
    with pytest.raises(ModelError, match="another config"):
        train_voila([(spec, frames)], out, VoilaConfig(**{**TINY.to_dict(), "seed": 1, "rae": TINY.rae}), progress=False)
    done = train_voila([(spec, frames)], out, TINY, progress=False, lineage={"demo": "corridor.mp4"})
    assert done == out and not partial.exists()
    assert {"policy.zip", "rae.pt", "metrics.json", "lineage.json", "reward.png", "config.json"} <= {p.name for p in out.iterdir()}
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["env_steps"] == 60 and metrics["episodes"] and len(metrics["rae_losses"]) == 1
    lineage = json.loads((out / "lineage.json").read_text())
    assert {"method": "voila", "world": "corridor", "demo": "corridor.mp4"}.items() <= lineage.items()
    with pytest.raises(ModelError, match="never overwritten"):
        train_voila([(spec, frames)], out, TINY, progress=False)
    scored = rollouts(out, spec, true_path, count=1, max_steps=20)
    assert scored["rollouts"] == 1 and np.isfinite(scored["hausdorff_m"]) and scored["hausdorff_m"] > 0
    assert len(scored["per_rollout"][0]["path"]) == scored["per_rollout"][0]["steps"] + 1
    # What the service loads (actor.pt, weights only) is SAC's deterministic action.
    from stable_baselines3 import SAC
    sac = SAC.load(str(out / "policy.zip"), device="cpu")
    actor = ActorNet.from_checkpoint(torch.load(out / "actor.pt", weights_only=True))
    states = np.random.default_rng(0).normal(size=(16, actor.state_dim)).astype(np.float32)
    assert np.allclose(np.stack([actor.act(s) for s in states]), sac.predict(states, deterministic=True)[0], atol=1e-5)


def test_the_services_driver_reads_the_state_the_environment_trained_on(corridor):
    """One frame at a time, ``PolicyDriver`` (the service) builds the same state as the training wrapper and
    holds the same steering and throttle, so a policy drives as it learned to."""
    spec, _, _ = corridor
    torch.manual_seed(0)
    rae = RegularisedAutoencoder(8).eval()
    env = make_state_env([(spec, [])], "voila", rae, 0, settings=EnvSettings(width=160, height=120), score=False)
    actions = np.random.default_rng(0).uniform(-1, 1, (8, 2)).astype(np.float32)
    seen: list[np.ndarray] = []
    driver = PolicyDriver(lambda st: (seen.append(st), actions[len(seen) - 1])[1], "latent")
    try:
        state, _ = env.reset(seed=0)
        for k in range(len(actions)):
            command = driver.step(encode_images(rae, env.unwrapped.observe()["image"][None])[0])
            assert np.allclose(seen[k], state, atol=1e-6), k
            state, *_ = env.step(actions[k])
            control = env.unwrapped.control
            assert (command["steer"], command["throttle"]) == pytest.approx((control.steer, control.throttle))
            assert (command["v"], command["omega"]) == pytest.approx(velocity_command(control, Controls()))
    finally:
        env.close()


def test_the_lidar_variant_learns_on_the_scan(tmp_path, corridor):
    spec, frames, true_path = corridor
    # Two worlds at once (the road tracks train on two): here the corridor and its mirror image.
    mirrored = parse_world({**CORRIDOR, "name": "corridor_b", "walls": CORRIDOR["walls"][::-1]})
    lidar = VoilaConfig(**{**TINY.to_dict(), "method": "voila_lidar", "rae": TINY.rae})
    out = train_voila([(spec, frames), (mirrored, frames)], tmp_path / "lidar", lidar, progress=False)
    assert not (out / "rae.pt").exists() and (out / "policy.zip").exists()
    assert json.loads((out / "lineage.json").read_text())["world"] == ["corridor", "corridor_b"]
    assert rollouts(out, spec, true_path, count=1, max_steps=10)["rollouts"] == 1


def test_train_voila_refuses_a_broken_demo_in_one_line(tmp_path):
    (tmp_path / "walk.mp4").write_text("not a video")
    r = run_cli("train", "voila", str(tmp_path / "walk.mp4"), "--world", "hallway_patrol", "--out", str(tmp_path / "p"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "walk.mp4" in r.stderr
    assert not (tmp_path / "p").exists() and not (tmp_path / "p.partial").exists()


def test_gaifos_reward_is_minus_log_one_minus_d_and_its_loss_falls_as_d_separates():
    logits = torch.tensor([-3.0, 0.0, 2.5])
    d = torch.sigmoid(logits)
    assert torch.allclose(imitation_reward(logits), -torch.log(1 - d), atol=1e-5)
    disc = TransitionDiscriminator(4)
    s, s_next = torch.zeros(2, 4), torch.ones(2, 4)
    assert disc(s, s_next).shape == (2,)
    confused = discriminator_loss(torch.zeros(8), torch.zeros(8))
    assert float(confused) == pytest.approx(2 * np.log(2), abs=1e-5)
    assert float(discriminator_loss(torch.full((8,), 4.0), torch.full((8,), -4.0))) < 0.1 < float(confused)


def test_gaifo_trains_on_the_same_state_resumes_and_its_policy_drives(tmp_path, corridor):
    spec, frames, true_path = corridor
    cfg = GaifoConfig(steps=64, random_frames=40, n_steps=32, disc_epochs=1, camera=(160, 120),
                      rae=RaeConfig(epochs=1, batch_size=16))
    partial = train_gaifo([(spec, frames)], tmp_path / "gaifo", cfg, progress=False, stop_after_steps=32)
    assert (partial / "checkpoint.zip").exists() and (partial / "disc.pt").exists()
    out = train_gaifo([(spec, frames)], tmp_path / "gaifo", cfg, progress=False)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["env_steps"] == 64 and len(metrics["disc_losses"]) == 2 and (out / "policy.zip").exists()
    assert rollouts(out, spec, true_path, count=1, max_steps=10)["rollouts"] == 1


def test_the_driver_clips_actions_keeps_the_least_throttle_and_starts_afresh_on_reset():
    states: list[np.ndarray] = []
    driver = PolicyDriver(lambda st: (states.append(st), np.array([5.0, -5.0]))[1], "scan")
    first = driver.step(np.full(64, np.inf))  # a beam that sees nothing reads the laser's range
    assert first["action"] == [1.0, -1.0] and (first["steer"], first["throttle"]) == (0.25, 0.25)
    assert first["v"] == pytest.approx(0.25 * 0.8) and first["omega"] == pytest.approx(0.25 * 1.2)
    assert np.allclose(states[0][:64], 1.0) and states[0][64:].tolist() == [0.0, 0.0, 0.0, 0.25]
    for _ in range(5):
        last = driver.step(np.full(64, 4.0))
    assert (last["steer"], last["throttle"], last["step"]) == (1.0, 0.25, 6)
    assert np.allclose(states[-1][:64], 0.5) and states[-1][64:].tolist() == [1.0, -1.0, 1.0, 0.25]
    driver.reset()
    assert driver.step(np.zeros(64))["step"] == 1 and states[-1][64:].tolist() == [0.0, 0.0, 0.0, 0.25]
    with pytest.raises(ValueError, match="non-finite"):
        PolicyDriver(lambda st: np.zeros(2), "latent").step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="'latent' or 'scan'"):
        PolicyDriver(lambda st: np.zeros(2), "pixels")


def test_training_starts_may_spread_along_the_route_while_evaluation_starts_at_the_worlds_start(corridor):
    spec, _, _ = corridor
    xs = {}
    for share in (0.0, 1.0):
        env = VoilaEnv(spec, [], EnvSettings(width=160, height=120, start_along_route=share), seed=0, score=False)
        try:
            poses = [env.reset(seed=k)[1]["pose"] for k in range(12)]
        finally:
            env.close()
        xs[share] = np.array([p[0] for p in poses])
        assert all(abs(p[1] - 2.0) <= 0.31 and abs(np.degrees(p[2])) <= 10.01 for p in poses), share  # heading along it
    assert np.all(np.abs(xs[0.0] - 1.0) <= 0.31)  # the route runs from x = 1 to 6.5 m
    assert xs[1.0].max() - xs[1.0].min() > 2.5 and xs[1.0].max() < 1.0 + 0.9 * 5.5 + 0.31

"""The VOILA training job: one demonstration video and a world in, a driving policy artifact out.

Steps (dissertation chapter 3): the demo's ORB features; random rollouts of the robot's camera in the
world; a regularised autoencoder trained on them and frozen; SAC (stable-baselines3, a 3 x 256 policy
and critics) on the autoencoder's latent of the last 3 views plus the last action and the throttle and
steering state, rewarded by the demo's match density. ``method="voila_lidar"`` learns on the laser
scan instead (the reward still comes from the camera).

Artifact (``POLICY/``, immutable once complete): ``policy.zip`` (SB3), ``rae.pt`` (the encoder, for the
image state), ``config.json``, ``metrics.json`` (episode rewards and lengths, env steps, minutes),
``lineage.json`` (demo, world, method), ``reward.png`` (the reward curve), ``actor.pt`` (the policy's actor
alone, tensors only: what the service loads, models/actor.py). The run works in
``POLICY.partial/``: the autoencoder once, then a checkpoint of the policy and its replay buffer every
``checkpoint_every`` steps, so a killed run resumes where it was when started again with the same
arguments; the folder is renamed only when complete.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from alignav.models.actor import ActorNet
from alignav.models.drive import hausdorff_m
from alignav.models.errors import ModelError
from alignav.models.rae import RaeConfig, RegularisedAutoencoder, encode_images, make_optimiser, prepare_images, rae_loss, random_shift
from alignav.models.voila import Features, RewardSettings, detect, make_detector
from alignav.models.voila_config import VoilaConfig

log = logging.getLogger(__name__)


def export_actor(sac) -> ActorNet:
    """The SAC policy's actor (its deterministic action) as a plain network, for serving without stable-baselines3."""
    net = ActorNet(int(sac.observation_space.shape[0]), tuple(sac.actor.net_arch), int(sac.action_space.shape[0]))
    net.latent_pi.load_state_dict(sac.actor.latent_pi.state_dict())
    net.mu.load_state_dict(sac.actor.mu.state_dict())
    return net.eval()


def open_work(out: Path, config: dict) -> Path:
    """``OUT.partial``, the folder a policy run works in: made with ``config.json`` for a new run, reused for a
    cut run of the same config; ModelError when ``OUT`` is complete or the partial run has another config."""
    if out.exists():
        raise ModelError(f"{out} exists already: a policy artifact is never overwritten")
    work = out.with_name(out.name + ".partial")
    torch.set_num_threads(max(1, os.cpu_count() or 1))
    cfg_path = work / "config.json"
    if cfg_path.exists():
        if json.loads(cfg_path.read_text()) != json.loads(json.dumps(config)):  # tuples are lists in JSON
            raise ModelError(f"{work} holds a run with another config; remove it or use another --out")
        return work
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    cfg_path.write_text(json.dumps(config, indent=1))
    return work


def demo_features(frames: list[np.ndarray], detector: str = "orb") -> list[Features]:
    det = make_detector(detector)
    return [detect(det, f) for f in frames]


def random_rollout_images(env, frames: int, seed: int, progress: bool = True) -> np.ndarray:
    """Camera images of a random policy driving the robot (episodes restart on collision or time-out)."""
    rng = np.random.default_rng(seed)
    images = []
    obs, _ = env.reset(seed=seed)
    bar = tqdm(total=frames, unit="frame", desc="random rollouts", disable=not progress)
    while len(images) < frames:
        images.append(obs["image"])
        bar.update(1)
        obs, _, done, truncated, _ = env.step(rng.uniform(-1, 1, 2) + np.array([0.0, 0.3]))
        if done or truncated:
            obs, _ = env.reset(seed=int(rng.integers(1 << 31)))
    bar.close()
    return np.stack(images)


def train_rae(images: np.ndarray, cfg: RaeConfig, progress: bool = True) -> tuple[RegularisedAutoencoder, list[float]]:
    """The autoencoder trained on ``images`` (uint8 ``[N, H, W, 3]``); returns it and the loss per epoch."""
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    model = RegularisedAutoencoder(cfg.latent_dim)
    opt = make_optimiser(model, cfg)
    x_all = prepare_images(images)
    losses = []
    for _ in tqdm(range(cfg.epochs), unit="epoch", desc="autoencoder", disable=not progress):
        model.train()
        order = torch.randperm(len(x_all), generator=gen)
        total = 0.0
        for i in range(0, len(order), cfg.batch_size):
            x = x_all[order[i:i + cfg.batch_size]]
            loss = rae_loss(model, x, random_shift(x, cfg.shift_px, gen), cfg)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(x)
        losses.append(total / len(x_all))
    model.eval()
    return model, losses


def make_state_env(tasks: list[tuple], method: str, rae: RegularisedAutoencoder | None, seed: int,
                   reward: RewardSettings | None = None, settings=None, score: bool = True):
    """The environment with the policy's state (the autoencoder's stacked latents, or the laser scan) over
    ``tasks``: (world spec, demo features) pairs, one drawn per episode; ``score=False``: no reward (driving
    a trained policy needs none)."""
    from alignav.sim.voila_env import LatentState, ScanState, TaskMix, VoilaEnv
    envs = [VoilaEnv(spec, demo, settings, reward, seed=seed + k, score=score) for k, (spec, demo) in enumerate(tasks)]
    env = envs[0] if len(envs) == 1 else TaskMix(envs, seed)
    if method == "voila_lidar":
        return ScanState(env)
    if rae is None:
        raise ValueError("the image state needs the autoencoder")
    return LatentState(env, lambda img: encode_images(rae, img[None])[0], rae.latent_dim)


def autoencoder_for(work: Path, featured: list[tuple], random_frames: int, cfg: RaeConfig, seed: int,
                    progress: bool = True, camera: tuple[int, int] = (320, 240),
                    start_along_route: float = 0.0) -> RegularisedAutoencoder:
    """The run's autoencoder: ``work/rae.pt`` if a cut run made it already, else random rollouts shared out
    between the worlds and the autoencoder trained on them (saved whole, then renamed into place)."""
    rae_path = work / "rae.pt"
    rae = RegularisedAutoencoder(cfg.latent_dim)
    if rae_path.exists():
        rae.load_state_dict(torch.load(rae_path, weights_only=True))
        rae.eval()
        return rae
    from alignav.sim.voila_env import EnvSettings, VoilaEnv
    parts = []
    for k, (spec, demo) in enumerate(featured):
        collector = VoilaEnv(spec, demo, EnvSettings(width=camera[0], height=camera[1], start_along_route=start_along_route),
                             seed=seed + k, score=False)
        try:
            n = random_frames // len(featured) + (k < random_frames % len(featured))
            parts.append(random_rollout_images(collector, n, seed + k, progress))
        finally:
            collector.close()
    rae, losses = train_rae(np.concatenate(parts), cfg, progress)
    torch.save(rae.state_dict(), work / "rae.tmp")
    os.replace(work / "rae.tmp", rae_path)
    (work / "rae_losses.json").write_text(json.dumps(losses))
    return rae


class _Progress:
    """SB3 callback pieces: a progress bar, the episode log and the checkpoints (built lazily: SB3 imports)."""

    @staticmethod
    def make(work: Path, total: int, done: int, every: int, progress: bool, episodes: list[dict],
             on_progress: Callable[[int, int], None] | None = None, report_every: int = 100):
        from stable_baselines3.common.callbacks import BaseCallback

        class Callback(BaseCallback):
            def _on_training_start(self) -> None:
                self.bar = tqdm(total=total, initial=done, unit="step", desc="SAC", disable=not progress)
                self.ep_reward, self.ep_len = 0.0, 0

            def _on_step(self) -> bool:
                self.bar.update(1)
                self.ep_reward += float(self.locals["rewards"][0])
                self.ep_len += 1
                if self.locals["dones"][0]:
                    info = self.locals["infos"][0]
                    episodes.append({"step": int(self.num_timesteps), "reward": self.ep_reward, "length": self.ep_len,
                                     "end": info.get("reason", ""), "frame": int(info.get("frame", 0))})
                    self.ep_reward, self.ep_len = 0.0, 0
                if self.num_timesteps % every == 0:
                    _checkpoint(self.model, work, episodes)
                if on_progress is not None and self.num_timesteps % report_every == 0:
                    on_progress(int(self.num_timesteps), total)
                return True

            def _on_training_end(self) -> None:
                self.bar.close()

        return Callback()


def _checkpoint(model, work: Path, episodes: list[dict]) -> None:
    """The policy, its replay buffer and the episode log, each written whole then renamed into place."""
    for name, save in (("checkpoint.zip", model.save), ("replay.pkl", model.save_replay_buffer)):
        tmp = work / f"tmp-{name}"
        save(str(tmp))
        os.replace(tmp, work / name)
    _write_json(work / "episodes.json", episodes)


def _write_json(path: Path, value) -> None:
    """Written whole, then renamed into place: a reader never sees half of it."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(value))
    os.replace(tmp, path)


def train_voila(tasks: list[tuple], out: str | Path, config: VoilaConfig, progress: bool = True,
                lineage: dict | None = None, stop_after_steps: int | None = None,
                on_progress: Callable[[int, int], None] | None = None, live_episodes: bool = False) -> Path:
    """Train a policy on ``tasks``, (world spec, demo frames) pairs (one, or several drawn per episode); returns
    the artifact path. ``stop_after_steps`` ends the run early, leaving the checkpoint, as a kill would (tests).
    ``on_progress(steps_done, steps_total)`` is called every 100 steps (the job's report; it may raise to stop);
    ``live_episodes``: the episodes so far are written to ``OUT.partial/episodes-live.json`` then too (for a
    reward curve while it trains; the checkpoint's own log is written only with the checkpoint)."""
    from stable_baselines3 import SAC
    if not tasks:
        raise ValueError("no (world, demonstration) to learn from")
    out = Path(out)
    work = open_work(out, config.to_dict())
    t0 = time.perf_counter()
    featured = [(spec, demo_features(frames)) for spec, frames in tasks]
    rae = autoencoder_for(work, featured, config.random_frames, config.rae, config.seed, progress, config.camera,
                          config.start_along_route) if config.method == "voila" else None
    from alignav.sim.voila_env import EnvSettings
    env = make_state_env(featured, config.method, rae, config.seed, settings=EnvSettings(
        width=config.camera[0], height=config.camera[1], start_along_route=config.start_along_route))
    try:
        episodes: list[dict] = json.loads((work / "episodes.json").read_text()) if (work / "episodes.json").exists() else []
        if (work / "checkpoint.zip").exists():
            model = SAC.load(str(work / "checkpoint.zip"), env=env, device="cpu")
            model.load_replay_buffer(str(work / "replay.pkl"))
            done = int(model.num_timesteps)
        else:
            model = SAC("MlpPolicy", env, learning_rate=config.lr, buffer_size=config.buffer_size,
                        learning_starts=config.learning_starts, batch_size=config.batch_size, gamma=config.gamma,
                        policy_kwargs={"net_arch": [256, 256, 256]}, seed=config.seed, device="cpu", verbose=0)
            done = 0
        target = config.steps if stop_after_steps is None else min(config.steps, stop_after_steps)
        if target > done:
            def report(steps: int, total: int) -> None:
                if live_episodes:
                    _write_json(work / "episodes-live.json", episodes)
                if on_progress is not None:
                    on_progress(steps, total)
            callback = _Progress.make(work, config.steps, done, config.checkpoint_every, progress, episodes, report)
            model.learn(total_timesteps=target - done, callback=callback, reset_num_timesteps=False)
            _checkpoint(model, work, episodes)
        if target < config.steps:
            return work
        model.save(str(work / "policy.zip"))
        torch.save(export_actor(model).to_checkpoint(), work / "actor.pt")
    finally:
        env.close()
    minutes = (time.perf_counter() - t0) / 60
    prior = json.loads((work / "metrics.json").read_text())["train_minutes"] if (work / "metrics.json").exists() else 0.0
    metrics = {"env_steps": config.steps, "episodes": episodes, "train_minutes": prior + minutes,
               "rae_losses": json.loads((work / "rae_losses.json").read_text()) if (work / "rae_losses.json").exists() else []}
    (work / "metrics.json").write_text(json.dumps(metrics))
    worlds = [spec.name for spec, _ in tasks]
    (work / "lineage.json").write_text(json.dumps((lineage or {}) | {
        "method": config.method, "world": worlds[0] if len(worlds) == 1 else worlds,
        "demo_frames": [len(frames) for _, frames in tasks] if len(tasks) > 1 else len(tasks[0][1])}, indent=1))
    plot_rewards(episodes, work / "reward.png", f"{config.method} in {', '.join(worlds)}")
    for f in ("checkpoint.zip", "replay.pkl", "episodes.json", "episodes-live.json"):
        (work / f).unlink(missing_ok=True)
    os.replace(work, out)
    return out


def plot_rewards(episodes: list[dict], out: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 3.5))
    if episodes:
        steps = np.array([e["step"] for e in episodes])
        rewards = np.array([e["reward"] for e in episodes])
        ax.plot(steps, rewards, ".", alpha=0.3, label="episode")
        k = max(1, len(rewards) // 20)
        ax.plot(steps[k - 1:], np.convolve(rewards, np.ones(k) / k, mode="valid"), label=f"mean of {k}")
        ax.legend()
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode reward")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def load_policy(artifact: str | Path):
    """A trained policy's SB3 model (VOILA's SAC or GAIfO's PPO), the state it reads (``voila``: the
    autoencoder's latents; ``voila_lidar``: the scan), for the image state its frozen autoencoder, and the
    camera size it learned with."""
    from stable_baselines3 import SAC
    artifact = Path(artifact)
    if not (artifact / "policy.zip").exists():
        raise ModelError(f"{artifact}: not a VOILA policy artifact (no policy.zip)")
    raw = json.loads((artifact / "config.json").read_text())
    rae = None
    if raw["method"] in ("voila", "gaifo"):  # the image state
        rae = RegularisedAutoencoder(raw["rae"]["latent_dim"])
        rae.load_state_dict(torch.load(artifact / "rae.pt", weights_only=True))
        rae.eval()
    camera = tuple(raw.get("camera", (320, 240)))
    if raw["method"] == "gaifo":
        from stable_baselines3 import PPO
        return PPO.load(str(artifact / "policy.zip"), device="cpu"), "voila", rae, camera
    return SAC.load(str(artifact / "policy.zip"), device="cpu"), raw["method"], rae, camera


def rollouts(artifact: str | Path, spec, true_path: np.ndarray, count: int = 5, seed: int = 100, max_steps: int = 1500,
             goal_radius_m: float = 1.0) -> dict:
    """The policy driven from ``count`` randomised starts, deterministically, with no demonstration (it needs
    none to drive). A rollout ends at a collision, within ``goal_radius_m`` of the demonstrated path's end
    (evaluation only: the true path), or after ``max_steps``."""
    from alignav.sim.voila_env import EnvSettings
    model, state, rae, camera = load_policy(artifact)
    env = make_state_env([(spec, [])], state, rae, seed, None, EnvSettings(max_steps=max_steps, width=camera[0],
                                                                          height=camera[1]), score=False)
    out = []
    try:
        for k in range(count):
            state, info = env.reset(seed=seed + k)
            path, collided, reached = [info["pose"][:2].copy()], False, False
            for _ in range(max_steps):
                action, _ = model.predict(state, deterministic=True)
                state, _, done, truncated, info = env.step(action)
                path.append(info["pose"][:2].copy())
                collided = bool(info["collided"])
                reached = bool(np.linalg.norm(info["pose"][:2] - true_path[-1]) < goal_radius_m)
                if collided or reached or truncated:
                    break
            xy = np.array(path)
            out.append({"hausdorff_m": hausdorff_m(xy, true_path), "collided": collided, "reached_end": reached,
                        "steps": len(xy) - 1, "path": np.round(xy, 3).tolist()})
    finally:
        env.close()
    return {"hausdorff_m": float(np.mean([r["hausdorff_m"] for r in out])), "collisions": sum(r["collided"] for r in out),
            "reached_end": sum(r["reached_end"] for r in out), "rollouts": count, "per_rollout": out}

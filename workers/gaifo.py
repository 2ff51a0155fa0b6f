"""The GAIfO training job (VOILA's baseline): the same demonstration, worlds and autoencoder state as VOILA,
a learned reward in place of the match density, and PPO (on-policy, as the thesis ran GAIfO).

Each PPO rollout (``n_steps`` environment steps) is rewarded by the discriminator as it stands,
``softplus(D(z_t-1, z_t))`` on the learner's latent transitions; after the rollout the discriminator
trains for ``disc_epochs`` on that rollout's transitions against the demonstration's (consecutive demo
frames through the same frozen autoencoder). Episodes end at a collision or the time limit (there is no
match count to lose). The artifact is VOILA's shape (``policy.zip`` a PPO policy, ``rae.pt``,
``disc.pt``, ``metrics.json``, ``lineage.json``, ``reward.png``), checkpointed after every rollout and
resumed from ``POLICY.partial`` like VOILA's, so ``workers.voila.rollouts`` scores either.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tqdm import tqdm

from alignav.models.gaifo import TransitionDiscriminator, discriminator_loss, imitation_reward
from alignav.models.rae import RaeConfig, encode_images

from .voila import autoencoder_for, demo_features, make_state_env, open_work, plot_rewards


@dataclass(frozen=True)
class GaifoConfig:
    """steps: PPO's environment steps (the thesis gave GAIfO 10 times VOILA's); n_steps: a rollout;
    disc_epochs, disc_lr, disc_batch: the discriminator's training after each rollout."""

    method: str = "gaifo"
    steps: int = 90_000
    random_frames: int = 3000
    n_steps: int = 1024
    disc_epochs: int = 5
    disc_lr: float = 3e-4
    disc_batch: int = 256
    seed: int = 0
    camera: tuple[int, int] = (320, 240)
    start_along_route: float = 0.0  # as VOILA's (the same environment)
    rae: RaeConfig = field(default_factory=RaeConfig)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


class LearnedReward(gym.Wrapper):
    """The environment's reward replaced by the discriminator's on the last latent transition of the state
    (``LatentState``'s layout: the stacked latents first, the newest last); the transitions are kept for D."""

    def __init__(self, env: gym.Env, disc: TransitionDiscriminator, latent_dim: int):
        super().__init__(env)
        self.disc, self.d = disc, latent_dim
        self.transitions: list[np.ndarray] = []

    def step(self, action):
        state, _, done, truncated, info = self.env.step(action)
        pair = np.asarray(state[self.d:3 * self.d], np.float32)  # z_t-1 and z_t
        self.transitions.append(pair)
        with torch.no_grad():
            logit = self.disc(torch.as_tensor(pair[None, :self.d]), torch.as_tensor(pair[None, self.d:]))
        return state, float(imitation_reward(logit)[0]), done, truncated, info


def train_discriminator(disc: TransitionDiscriminator, opt: torch.optim.Optimizer, expert: np.ndarray,
                        learner: np.ndarray, epochs: int, batch: int, rng: np.random.Generator) -> float:
    """``epochs`` passes over the learner's transitions, each batch against as many of the expert's; mean loss."""
    d = expert.shape[1] // 2
    losses = []
    for _ in range(epochs):
        order = rng.permutation(len(learner))
        for i in range(0, len(order), batch):
            lb = torch.as_tensor(learner[order[i:i + batch]])
            eb = torch.as_tensor(expert[rng.integers(0, len(expert), len(lb))])
            loss = discriminator_loss(disc(eb[:, :d], eb[:, d:]), disc(lb[:, :d], lb[:, d:]))
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses.append(loss.item())
    return float(np.mean(losses)) if losses else 0.0


def train_gaifo(tasks: list[tuple], out: str | Path, config: GaifoConfig, progress: bool = True,
                lineage: dict | None = None, stop_after_steps: int | None = None) -> Path:
    """GAIfO on ``tasks``, (world spec, demo frames) pairs; returns the artifact path (``.partial`` when stopped)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    out = Path(out)
    work = open_work(out, config.to_dict())
    torch.manual_seed(config.seed)
    t0 = time.perf_counter()
    featured = [(spec, demo_features(frames)) for spec, frames in tasks]
    rae = autoencoder_for(work, featured, config.random_frames, config.rae, config.seed, progress, config.camera,
                          config.start_along_route)
    expert = np.concatenate([np.concatenate([z[:-1], z[1:]], axis=1) for z in
                             (encode_images(rae, np.stack(frames)) for _, frames in tasks)]).astype(np.float32)
    disc = TransitionDiscriminator(config.rae.latent_dim)
    opt = torch.optim.Adam(disc.parameters(), lr=config.disc_lr)
    rng = np.random.default_rng(config.seed)
    state = json.loads((work / "state.json").read_text()) if (work / "state.json").exists() else {"episodes": [], "disc_losses": []}
    if (work / "disc.pt").exists():
        saved = torch.load(work / "disc.pt", weights_only=True)
        disc.load_state_dict(saved["disc"])
        opt.load_state_dict(saved["opt"])
    from alignav.sim.voila_env import EnvSettings
    settings = EnvSettings(width=config.camera[0], height=config.camera[1], start_along_route=config.start_along_route)
    env = LearnedReward(make_state_env(featured, "voila", rae, config.seed, settings=settings, score=False), disc,
                        config.rae.latent_dim)
    try:
        if (work / "checkpoint.zip").exists():
            model = PPO.load(str(work / "checkpoint.zip"), env=env, device="cpu")
        else:
            model = PPO("MlpPolicy", env, n_steps=config.n_steps, batch_size=min(256, config.n_steps), seed=config.seed, device="cpu",
                        policy_kwargs={"net_arch": [256, 256, 256]}, verbose=0)
        done = int(model.num_timesteps)
        target = config.steps if stop_after_steps is None else min(config.steps, stop_after_steps)

        class Callback(BaseCallback):
            def _on_training_start(self) -> None:
                self.bar = tqdm(total=config.steps, initial=done, unit="step", desc="GAIfO", disable=not progress)
                self.ep = 0.0

            def _on_step(self) -> bool:
                self.bar.update(1)
                self.ep += float(self.locals["rewards"][0])
                if self.locals["dones"][0]:
                    state["episodes"].append({"step": int(self.num_timesteps), "reward": self.ep,
                                              "end": self.locals["infos"][0].get("reason", "")})
                    self.ep = 0.0
                return True

            def _on_rollout_end(self) -> None:
                learner = np.stack(env.transitions)
                env.transitions.clear()
                state["disc_losses"].append(train_discriminator(disc, opt, expert, learner, config.disc_epochs,
                                                                config.disc_batch, rng))
                model.save(str(work / "tmp-checkpoint.zip"))
                os.replace(work / "tmp-checkpoint.zip", work / "checkpoint.zip")
                torch.save({"disc": disc.state_dict(), "opt": opt.state_dict()}, work / "disc.tmp")
                os.replace(work / "disc.tmp", work / "disc.pt")
                (work / "state.tmp").write_text(json.dumps(state))
                os.replace(work / "state.tmp", work / "state.json")

            def _on_training_end(self) -> None:
                self.bar.close()

        if target > done:
            model.learn(total_timesteps=target - done, callback=Callback(), reset_num_timesteps=False)
        if target < config.steps:
            return work
        model.save(str(work / "policy.zip"))
    finally:
        env.close()
    prior = json.loads((work / "metrics.json").read_text())["train_minutes"] if (work / "metrics.json").exists() else 0.0
    (work / "metrics.json").write_text(json.dumps({"env_steps": config.steps, "episodes": state["episodes"],
                                                   "disc_losses": state["disc_losses"],
                                                   "train_minutes": prior + (time.perf_counter() - t0) / 60}))
    worlds = [spec.name for spec, _ in tasks]
    (work / "lineage.json").write_text(json.dumps((lineage or {}) | {"method": "gaifo", "world": worlds[0] if len(worlds) == 1
                                                                      else worlds}, indent=1))
    plot_rewards(state["episodes"], work / "reward.png", f"GAIfO in {', '.join(worlds)}")
    for f in ("checkpoint.zip", "state.json"):
        (work / f).unlink(missing_ok=True)
    os.replace(work, out)
    return out

"""Pictures a person would rather look at than read: world maps and multi-view patch grids."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from alignav.sim.scene import draw_ground_texture  # noqa: E402
from alignav.sim.worlds import WorldSpec  # noqa: E402


def draw_world_map(spec: WorldSpec, out: str | Path, paths: dict[str, np.ndarray] | None = None,
                   people: tuple[str, np.ndarray] | None = None) -> None:
    """Top-down picture of a world: its ground texture, region labels, obstacles, start, goal and paths;
    ``people``: (a label, their tracks ``[T, N, 2]``, NaN where absent), dotted, each ending in a dot."""
    tex = draw_ground_texture(spec, np.random.default_rng(0), px_per_m=32)
    sx, sy = spec.size_m
    fig, ax = plt.subplots(figsize=(min(16, 2 + sx * 0.6), min(12, 1.5 + sy * 0.6)))
    ax.imshow(tex, origin="lower", extent=(0, sx, 0, sy))
    for r in spec.regions:
        c = r.polygon.mean(axis=0)
        ax.text(c[0], c[1], r.terrain.replace("_", "\n"), ha="center", va="center", fontsize=8, color="white",
                bbox={"facecolor": "black", "alpha": 0.45, "pad": 1, "edgecolor": "none"})
    for o in spec.obstacles:
        if o.kind == "box":
            ax.add_patch(Rectangle((o.center[0] - o.size[0] / 2, o.center[1] - o.size[1] / 2), o.size[0], o.size[1],
                                   angle=o.yaw_deg, rotation_point="center", color="saddlebrown"))
        else:
            ax.add_patch(Circle(o.center, o.radius, color="saddlebrown"))
    for w in spec.walls:
        ax.plot([w.start[0], w.end[0]], [w.start[1], w.end[1]], color="dimgray", lw=max(1.5, w.thickness_m * 20),
                solid_capstyle="projecting")
    ax.add_patch(Circle(spec.start.center, max(spec.start.radius_m, 0.2), fill=False, color="cyan", lw=2))
    ax.text(*spec.start.center, "start", color="cyan", fontsize=9, ha="center", va="bottom")
    if spec.goal is not None:
        ax.add_patch(Circle(spec.goal.center, spec.goal.radius_m, fill=False, color="magenta", lw=2))
        ax.text(*spec.goal.center, "goal", color="magenta", fontsize=9, ha="center", va="bottom")
    for name, xy in (paths or {}).items():
        ax.plot(xy[:, 0], xy[:, 1], lw=2, label=name)
    if people is not None:
        label, tracks = people
        for n in range(tracks.shape[1]):
            seen = tracks[np.isfinite(tracks[:, n, 0]), n]
            if len(seen):
                ax.plot(seen[:, 0], seen[:, 1], ls=":", lw=1.5, color="white", label=label if n == 0 else None)
                ax.plot(*seen[-1], "o", color="white", ms=4)
    if paths or people is not None:
        ax.legend(loc="upper right", fontsize=8)
    ax.set_xlim(0, sx)
    ax.set_ylim(0, sy)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    pref = " > ".join("=".join(g) for g in spec.preference)
    ax.set_title(f"{spec.name} ({spec.lighting})" + (f"\npreference: {pref}" if pref else ""), fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def draw_view_grid(dataset, out: str | Path, rows: int = 10, views_per_row: int = 8) -> None:
    """A grid: one row per sample (spread over the dataset), its views left to right, tag on the left."""
    n = len(dataset)
    picks = np.linspace(0, n - 1, min(rows, n)).astype(int)
    fig, axes = plt.subplots(len(picks), views_per_row, figsize=(views_per_row * 1.1, len(picks) * 1.15))
    axes = np.atleast_2d(axes)
    for r, i in enumerate(picks):
        views = dataset.sample_views(int(i))
        for c in range(views_per_row):
            ax = axes[r, c]
            ax.axis("off")
            if c < len(views):
                ax.imshow(views[c])
        tag = dataset.samples[int(i)].get("tag") or ""
        axes[r, 0].set_title(f"#{i} {tag}", fontsize=7, loc="left")
    fig.suptitle("multi-view patches: each row is one spot of ground seen from earlier poses", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


def draw_alpha_curves(curves: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]], out: str | Path) -> None:
    """alpha(epsilon), the share of demonstration states a planner is within epsilon of, per (split, method)."""
    splits = sorted({split for split, _ in curves})
    fig, axes = plt.subplots(1, len(splits), figsize=(5 * len(splits), 4), squeeze=False)
    for ax, split in zip(axes[0], splits):
        for (sp, method), (eps, a) in sorted(curves.items()):
            if sp == split:
                ax.plot(eps, a, lw=2, label=method)
        ax.axvline(1.0, color="gray", ls=":", lw=1)
        ax.set_xlabel("epsilon (m)")
        ax.set_ylabel("alpha: share of states within epsilon")
        ax.set_ylim(0, 1.01)
        ax.set_title(split.replace("_", " "), fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def draw_social_runs(spec: WorldSpec, runs: dict[str, dict], out: str | Path) -> None:
    """Top-down: the scenario's walls, each method's robot path and the people's paths of the same trial
    (dashed, one colour per method; a dot where each person started)."""
    sx, sy = spec.size_m
    fig, ax = plt.subplots(figsize=(min(16, 2 + sx * 0.6), min(12, 1.5 + sy * 0.6)))
    for w in spec.walls:
        ax.plot([w.start[0], w.end[0]], [w.start[1], w.end[1]], color="dimgray", lw=max(1.5, w.thickness_m * 20))
    for o in spec.obstacles:
        ax.add_patch(Circle(o.center, o.footprint_radius(), color="saddlebrown"))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (method, run) in enumerate(runs.items()):
        c = colours[k % len(colours)]
        robot = np.asarray(run["robot_path"])
        ax.plot(robot[:, 0], robot[:, 1], color=c, lw=2.5, label=f"robot, {method}")
        people = np.asarray(run["people_paths"], dtype=float)
        people = np.where(people == -1.0, np.nan, people)
        for j in range(people.shape[1] if people.ndim == 3 else 0):
            ax.plot(people[:, j, 0], people[:, j, 1], color=c, lw=1, ls="--", alpha=0.8)
            first = np.flatnonzero(np.isfinite(people[:, j, 0]))
            if len(first):
                ax.plot(*people[first[0], j], "o", color=c, ms=4)
    ax.add_patch(Circle(spec.start.center, 0.3, fill=False, color="cyan", lw=2))
    if spec.goal is not None:
        ax.add_patch(Circle(spec.goal.center, spec.goal.radius_m, fill=False, color="magenta", lw=2))
    ax.set_xlim(0, sx)
    ax.set_ylim(0, sy)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"{spec.name}: robot (solid) and people (dashed), trial 0", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


MODE_COLOURS = {"yield": "tab:blue", "pass": "tab:orange", "none": "tab:gray"}


def draw_junction_runs(runs: dict[str, list[dict]], out: str | Path) -> None:
    """One panel per method: every trial's robot path through the T-junction coloured by the way it went
    (yield, pass, none), a cross where it touched the person; the person's path of trial 0 dashed."""
    fig, axes = plt.subplots(1, len(runs), figsize=(4.2 * len(runs), 4.2), squeeze=False)
    for ax, (method, trials) in zip(axes[0], runs.items()):
        for t in trials:
            robot = np.asarray(t["robot_path"])
            ax.plot(robot[:, 0], robot[:, 1], color=MODE_COLOURS[t["mode"]], lw=1.2, alpha=0.7)
            if t["collisions"]:
                ax.plot(*robot[-1], "x", color="red", ms=8)
        if trials:
            person = np.asarray(trials[0]["person_path"])
            ax.plot(person[:, 0], person[:, 1], color="black", ls="--", lw=1)
        counts = ", ".join(f"{m} {sum(t['mode'] == m for t in trials)}" for m in MODE_COLOURS)
        ax.set_title(f"{method}: {counts}", fontsize=9)
        ax.set_xlim(0, 13)
        ax.set_ylim(0, 12)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
    axes[0][0].set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)

"""PATERN: extrapolate an operator's terrain preferences to terrain that looks new but feels familiar.

Pre-adaptation (PATERN-): a visual encoder f_vis (3 conv layers of 5 x 5 kernels, 8-d) and a
proprioceptive encoder f_pro (3-layer MLP on the IPT spectra, 8-d), each trained with the triplet loss
(margin 1.0) on labelled samples: anchor and positive share a label, the negative has another. The
labels are terrain tags where there are tags, or the ranked STERLING clusters where there are not, so
PATERN runs as a wrapper over STERLING. u_vis is fitted from the operator's ranking of the labels (the
margin ranking loss of ``models.utility``); u_pro is trained to match the stop-gradient u_vis on the
paired samples.

Extrapolation (PATERN+): encode the adaptation set with f_pro, cluster it (k by silhouette), and give
each cluster the label of the nearest known terrain's f_pro centroid when it lies within the
threshold (1.0, the triplet margin); a cluster with nothing that near needs the operator. The
adaptation samples with an inherited label are aggregated with the pre-adaptation data and f_vis is
retrained on the lot; u_vis is refitted from the ranking.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor, nn
from torch.nn import functional as F

from .augment import augment
from .clustering import select_k
from .config import PaternConfig
from .encoders import prepare_patches
from .sterling import encode_patches

PATERN_DIM = 8
PATERN_VISUAL_ARCH = "conv5x5x3-gainfloor"  # stored with the weights: an artifact of another input is refused
GAIN_FLOOR = 0.3  # mean intensity (of 1) that darker patches are brought up to before the convolutions


def lift_dark_patches(x: Tensor, floor: float = GAIN_FLOOR) -> Tensor:
    """Patches ``[N, 3, H, W]`` in [-0.5, 0.5] (``prepare_patches``) whose mean intensity is below ``floor``
    scaled up to it, as a camera's gain rises in the dark; brighter patches are left as they are.

    At night the headlight's pool falls off with distance, so how dark a patch is says where it lies, not
    what it is: without this, PATERN+ in ``patern_pebble_night`` cost its own adaptation set's marble rocks
    0.77, and 0.02 at half their brightness; every costmap cell beyond 1.5 m came out at 0, and the robot
    drove into the rocks. In daylight the brightness is kept: normalising every patch (a floor of 1) made
    pebble pavement 3 m away, whose texture the bird's-eye view blurs, cost what marble rocks do, since
    the two differ in brightness far more than in colour (the robot orbited its start). Day patches lie at
    0.37 (grass) to 0.7 (marble rocks), night ones at 0.02 to 0.17."""
    lum = (x + 0.5).mean(dim=(1, 2, 3), keepdim=True).clamp_min(0.02)  # an unlit patch is not blown up to noise
    return (x + 0.5) * (floor / lum).clamp_min(1.0) - 0.5


class PaternVisualEncoder(nn.Module):
    """64 x 64 RGB patch -> 8-d representation: dark patches lifted (``lift_dark_patches``), then three 5 x 5
    convolutions with ReLU (about 0.26 M parameters).

    The strides keep it cheap enough for a costmap's worth of patches per frame. The representation is a
    unit vector: the triplet margin then fixes the scale that the extrapolation threshold is measured in
    (unnormalised, the embedding grows until the margin is small beside the spread within a terrain)."""

    def __init__(self, dim: int = PATERN_DIM, width: int = 32):
        super().__init__()
        w = width
        self.convs = nn.Sequential(
            nn.Conv2d(3, w, 5, stride=2, padding=2), nn.ReLU(inplace=True),
            nn.Conv2d(w, 2 * w, 5, stride=2, padding=2), nn.ReLU(inplace=True),
            nn.Conv2d(2 * w, 4 * w, 5, stride=2, padding=2), nn.ReLU(inplace=True))
        self.head = nn.Linear(4 * w, dim)

    def forward(self, x: Tensor) -> Tensor:
        return F.normalize(self.head(self.convs(lift_dark_patches(x)).mean(dim=(2, 3))), dim=1)


class ProprioEncoder(nn.Module):
    """Flattened IPT spectra [N, C * F] -> 8-d unit vector: a 3-layer MLP with ReLU."""

    def __init__(self, in_dim: int, dim: int = PATERN_DIM, hidden: int = 32):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(in_dim, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, hidden),
                                 nn.ReLU(inplace=True), nn.Linear(hidden, dim))

    def forward(self, x: Tensor) -> Tensor:
        return F.normalize(self.net(x.flatten(1)), dim=1)


def triplet_loss(anchor: Tensor, positive: Tensor, negative: Tensor, margin: float = 1.0) -> Tensor:
    """mean(max(0, |a - p| - |a - n| + margin)) with Euclidean distances (Schroff et al.)."""
    if not (anchor.shape == positive.shape == negative.shape) or anchor.ndim != 2:
        raise ValueError(f"triplet_loss takes three [N, D] tensors of one shape, got {anchor.shape}, "
                         f"{positive.shape}, {negative.shape}")
    d_pos = (anchor - positive).pow(2).sum(1).clamp_min(1e-12).sqrt()
    d_neg = (anchor - negative).pow(2).sum(1).clamp_min(1e-12).sqrt()
    return F.relu(d_pos - d_neg + margin).mean()


def sample_triplets(labels: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` (anchor, positive, negative) index triplets: positive of the anchor's label, negative of another.

    Anchors are drawn label-balanced, so a small terrain trains as much as a large one. Samples labelled
    below 0 are left out."""
    classes = np.unique(labels[labels >= 0])
    if len(classes) < 2:
        raise ValueError("triplets need at least two labels")
    members = {c: np.flatnonzero(labels == c) for c in classes}
    a_cls = rng.choice(classes, n)
    n_cls = np.array([rng.choice(classes[classes != c]) for c in a_cls])
    anchor = np.array([rng.choice(members[c]) for c in a_cls])
    positive = np.array([rng.choice(members[c]) for c in a_cls])
    negative = np.array([rng.choice(members[c]) for c in n_cls])
    return anchor, positive, negative


def train_visual_encoder(views: np.ndarray, offsets: np.ndarray, labels: np.ndarray, config: PaternConfig,
                         init: PaternVisualEncoder | None = None, steps: int | None = None,
                         on_step=None) -> tuple[PaternVisualEncoder, list[float]]:
    """f_vis by the triplet loss; every triplet member is a random (augmented) view of its sample."""
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    gen = torch.Generator().manual_seed(config.seed)
    model = PaternVisualEncoder()
    if init is not None:
        model.load_state_dict(init.state_dict())
    model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    history = []
    steps = config.visual_steps if steps is None else steps
    for step in range(steps):
        idx = np.concatenate(sample_triplets(labels, config.batch, rng))
        rows = offsets[idx] + rng.integers(0, offsets[idx + 1] - offsets[idx])
        x = augment(prepare_patches(views[rows]), config.augment, gen)
        a, p, n = model(x).split(config.batch)
        loss = triplet_loss(a, p, n, config.margin)
        opt.zero_grad()
        loss.backward()
        opt.step()
        history.append(float(loss.detach()))
        if on_step is not None:
            on_step(step + 1, steps)
    model.eval()
    return model, history


def train_proprio_encoder(ipt: np.ndarray, labels: np.ndarray, config: PaternConfig) -> tuple[ProprioEncoder, list[float]]:
    """f_pro by the triplet loss on the samples' IPT spectra."""
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed + 1)
    x = torch.as_tensor(np.asarray(ipt, dtype=np.float32)).flatten(1)
    model = ProprioEncoder(x.shape[1])
    opt = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    history = []
    for _ in range(config.proprio_steps):
        a, p, n = (model(x[i]) for i in sample_triplets(labels, config.batch, rng))
        loss = triplet_loss(a, p, n, config.margin)
        opt.zero_grad()
        loss.backward()
        opt.step()
        history.append(float(loss.detach()))
    model.eval()
    return model, history


def fit_proprio_utility(z_pro: np.ndarray, u_vis_target: np.ndarray, steps: int = 400, lr: float = 1e-2,
                        seed: int = 0):
    """u_pro trained so that u_pro(phi_pro) matches sg(u_vis(phi_vis)) of the paired visual samples (MSE)."""
    from .utility import UtilityMLP
    torch.manual_seed(seed)
    model = UtilityMLP(z_pro.shape[1])
    z = torch.as_tensor(z_pro, dtype=torch.float32)
    target = torch.as_tensor(u_vis_target, dtype=torch.float32).detach()  # the stop-gradient
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    for _ in range(steps):
        loss = F.mse_loss(model(z), target)
        opt.zero_grad()
        loss.backward()
        opt.step()
    model.eval()
    return model


def encode_visual(model: PaternVisualEncoder, patches: np.ndarray) -> np.ndarray:
    return encode_patches(model, patches, dim=PATERN_DIM)


@torch.no_grad()
def encode_proprio(model: ProprioEncoder, ipt: np.ndarray) -> np.ndarray:
    model.eval()
    return model(torch.as_tensor(np.asarray(ipt, dtype=np.float32))).numpy()


def centroids(z: np.ndarray, labels: np.ndarray) -> dict[int, np.ndarray]:
    """Label -> mean representation (labels below 0 left out)."""
    return {int(c): z[labels == c].mean(axis=0) for c in np.unique(labels[labels >= 0])}


def drop_small_labels(labels: np.ndarray, min_fraction: float = 0.02, min_size: int = 10) -> np.ndarray:
    """Labels of clusters too small to be a terrain (a handful of odd patches k-means split off) set to -1,
    so triplets and centroids are not drawn from them."""
    labels = np.asarray(labels, dtype=np.int64).copy()
    values, counts = np.unique(labels[labels >= 0], return_counts=True)
    for v, n in zip(values, counts):
        if n < max(min_size, min_fraction * len(labels)):
            labels[labels == v] = -1
    return labels


@dataclass(frozen=True)
class Extrapolation:
    """One adaptation-set cluster: which known terrain it feels like, and whether that is near enough."""

    cluster: int
    members: np.ndarray  # indices into the adaptation set
    nearest_known: int  # label of the nearest known f_pro centroid
    distance: float  # to that centroid, in f_pro space
    inherited: int | None  # the label it takes (nearest_known), or None: needs the operator
    visual_nearest: int  # label PATERN- would give it by look (nearest f_vis centroid of its mean)
    visual_agreement: float  # fraction of its samples whose nearest f_vis centroid is the inherited label
    runner_up: int | None = None  # the nearest known terrain ranked differently from nearest_known
    runner_up_distance: float | None = None
    ambiguous: bool = False  # within the threshold, but the runner-up is about as near (the operator decides)

    @property
    def needs_operator(self) -> bool:
        return self.inherited is None

    @property
    def visually_novel(self) -> bool:
        """PATERN- does not already see it as the terrain it feels like."""
        return self.inherited is None or self.visual_agreement < 0.8


def _distances(points: np.ndarray, cents: dict[int, np.ndarray]) -> tuple[list[int], np.ndarray]:
    keys = list(cents)
    return keys, np.linalg.norm(np.asarray(points)[..., None, :] - np.stack([cents[k] for k in keys]), axis=-1)


def _nearest(point: np.ndarray, cents: dict[int, np.ndarray]) -> tuple[int, float]:
    keys, d = _distances(point, cents)
    return keys[int(d.argmin())], float(d.min())


def extrapolate(z_pro_known: np.ndarray, labels_known: np.ndarray, z_pro_new: np.ndarray,
                z_vis_known: np.ndarray, z_vis_new: np.ndarray, config: PaternConfig,
                ranks: dict[int, int] | None = None) -> list[Extrapolation]:
    """Cluster the adaptation set by feel and match each cluster to the nearest known terrain within the threshold.

    ``ranks`` (known label -> the operator's rank, 0 best; default: every label its own rank) says which known
    terrains differ in preference. A cluster about as near one known terrain as another ranked differently
    (``ambiguity_ratio``) is ambiguous and put to the operator: in simulation bush's centroid lies 0.80 from
    both grass and marble rocks (half its samples nearest each), and which one it inherited changed with the
    recordings."""
    if len(z_pro_new) < 4:
        raise ValueError(f"the adaptation set has {len(z_pro_new)} samples; at least 4 are needed to cluster it")
    pro_c = centroids(z_pro_known, labels_known)
    vis_c = centroids(z_vis_known, labels_known)
    rank = {k: k if ranks is None else ranks.get(k, -1 - k) for k in pro_c}  # an unranked label: a rank of its own
    clusters = select_k(z_pro_new, k_max=min(config.k_max, len(z_pro_new) - 1), seed=config.seed)
    vis_keys, vis_d = _distances(z_vis_new, vis_c)
    per_sample_vis = np.array(vis_keys)[vis_d.argmin(1)]
    out = []
    for c in range(clusters.k):
        members = np.flatnonzero(clusters.labels == c)
        keys, d = _distances(z_pro_new[members].mean(axis=0), pro_c)
        order = np.argsort(d)
        nearest, dist = keys[order[0]], float(d[order[0]])
        other = [i for i in order if rank[keys[i]] != rank[nearest]]
        runner, runner_d = (keys[other[0]], float(d[other[0]])) if other else (None, None)
        ambiguous = dist <= config.threshold and runner_d is not None and dist > config.ambiguity_ratio * runner_d
        inherited = nearest if dist <= config.threshold and not ambiguous else None
        v_near, _ = _nearest(z_vis_new[members].mean(axis=0), vis_c)
        agree = float(np.mean(per_sample_vis[members] == (inherited if inherited is not None else -10**9)))
        out.append(Extrapolation(c, members, nearest, dist, inherited, v_near, agree, runner, runner_d, ambiguous))
    return out


def aggregate_labels(labels_known: np.ndarray, n_new: int, extrapolations: list[Extrapolation]) -> np.ndarray:
    """Labels of the aggregated set (known samples, then adaptation samples): inherited labels, -1 where the
    operator must decide (those samples are left out of the retraining). Every member of an inherited cluster
    takes its label, as in the thesis: leaving out the members whose own feel was nearest a terrain ranked
    differently was measured (bench/patern.py) and cost the pebble night 99.4 -> 97.5 % aligned."""
    new = np.full(n_new, -1, dtype=np.int64)
    for e in extrapolations:
        if e.inherited is not None:
            new[e.members] = e.inherited
    return np.concatenate([np.asarray(labels_known, dtype=np.int64), new])


@dataclass
class PaternModel:
    """f_vis, f_pro, u_vis and u_pro, and the ranking of the labels u_vis was fitted to (best first)."""

    visual: PaternVisualEncoder
    proprio: ProprioEncoder
    u_vis: nn.Module
    u_pro: nn.Module
    groups: list[list[int]]
    rank_costs: tuple[float, ...]  # mean C = exp(-u_vis) of each ranked group's samples, best first (the
    # planner's 0 ... 1, models.utility.rank_calibrated_cost)


def fit_patern_utilities(visual: PaternVisualEncoder, proprio: ProprioEncoder, patches: np.ndarray, ipt: np.ndarray,
                         labels: np.ndarray, groups: list[list[int]], config: PaternConfig) -> PaternModel:
    """u_vis from the ranking (margin ranking loss over labels), u_pro matching sg(u_vis) on the paired samples."""
    from .utility import UtilityConfig, fit_utility, group_costs, utility_of
    keep = labels >= 0
    present = set(np.unique(labels[keep]).tolist())
    groups = [g for g in ([c for c in g if c in present] for g in groups) if g]  # terrains with samples only
    z_vis = encode_visual(visual, patches[keep])
    u_vis, _ = fit_utility(z_vis, labels[keep], groups, UtilityConfig(seed=config.seed))
    u = utility_of(u_vis, z_vis)
    u_pro = fit_proprio_utility(encode_proprio(proprio, ipt[keep]), u, seed=config.seed)
    return PaternModel(visual, proprio, u_vis, u_pro, groups, tuple(group_costs(u, labels[keep], groups)))


def train_patern_minus(views: np.ndarray, offsets: np.ndarray, patches: np.ndarray, ipt: np.ndarray,
                       labels: np.ndarray, groups: list[list[int]], config: PaternConfig = PaternConfig(),
                       on_step=None) -> PaternModel:
    """PATERN-: both encoders by the triplet loss on the labelled pre-adaptation samples, then the utilities.

    ``patches`` holds one view per sample (what the utilities are fitted on); ``views``/``offsets`` all views."""
    visual, _ = train_visual_encoder(views, offsets, labels, config, on_step=on_step)
    proprio, _ = train_proprio_encoder(ipt, labels, config)
    return fit_patern_utilities(visual, proprio, patches, ipt, labels, groups, config)


def train_patern_plus(prior: PaternModel, views: np.ndarray, offsets: np.ndarray, patches: np.ndarray, ipt: np.ndarray,
                      labels: np.ndarray, groups: list[list[int]], config: PaternConfig = PaternConfig(),
                      on_step=None) -> PaternModel:
    """PATERN+: f_vis retrained (from PATERN-'s weights) on the aggregated samples with their inherited labels,
    u_vis and u_pro refitted; f_pro is kept (it is what the extrapolation was measured in).

    Samples labelled -1 (the operator has not decided) are left out."""
    keep = np.flatnonzero(labels >= 0)
    sub_offsets = np.concatenate([[0], np.cumsum(offsets[keep + 1] - offsets[keep])])
    rows = np.concatenate([np.arange(offsets[i], offsets[i + 1]) for i in keep])
    visual, _ = train_visual_encoder(views[rows], sub_offsets, labels[keep], config, init=prior.visual,
                                     on_step=on_step)
    return fit_patern_utilities(visual, prior.proprio, patches, ipt, labels, groups, config)


class PaternNetworks(nn.Module):
    """What a PATERN model artifact holds: f_vis (deployed, as ``visual``), f_pro and u_pro (for the next
    extrapolation and the report)."""

    method = "patern"

    def __init__(self, proprio_in: int):
        super().__init__()
        self.visual = PaternVisualEncoder()
        self.proprio = ProprioEncoder(proprio_in)
        from .utility import UtilityMLP
        self.u_pro = UtilityMLP(PATERN_DIM)

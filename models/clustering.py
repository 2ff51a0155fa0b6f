"""Clustering representations so an operator ranks a handful of clusters, and scoring clusters against tags."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from sklearn.cluster import KMeans
from sklearn.metrics import normalized_mutual_info_score, silhouette_score


@dataclass
class Clustering:
    k: int
    labels: np.ndarray  # [N]
    centroids: np.ndarray  # [k, D]
    silhouettes: dict[int, float]  # k -> score

    def assign(self, z: np.ndarray) -> np.ndarray:
        """Nearest centroid of each representation."""
        d = ((z[:, None, :] - self.centroids[None]) ** 2).sum(-1)
        return d.argmin(axis=1)


def kmeans(z: np.ndarray, k: int, seed: int = 0) -> KMeans:
    return KMeans(n_clusters=k, n_init=10, random_state=seed).fit(z)


def select_k(z: np.ndarray, k_max: int = 10, k_min: int = 2, seed: int = 0) -> Clustering:
    """k-means for k = k_min..k_max; the k with the best silhouette score wins."""
    k_max = min(k_max, len(z) - 1)
    if k_max < k_min:
        raise ValueError(f"need more than {k_min} samples to cluster, got {len(z)}")
    scores, fits = {}, {}
    for k in range(k_min, k_max + 1):
        fits[k] = kmeans(z, k, seed)
        scores[k] = float(silhouette_score(z, fits[k].labels_, random_state=seed))
    best = max(scores, key=scores.__getitem__)
    return Clustering(best, fits[best].labels_.copy(), fits[best].cluster_centers_.copy(), scores)


def matched_tags(labels: np.ndarray, tags: np.ndarray, unmatched: str = "unmatched") -> np.ndarray:
    """Each sample's tag as its cluster is taken for under the best one-to-one matching of clusters to tags
    (Hungarian); samples of clusters left unmatched get ``unmatched``."""
    clusters, tag_names = np.unique(labels), np.unique(tags)
    table = np.array([[np.sum((labels == c) & (tags == t)) for t in tag_names] for c in clusters])
    rows, cols = linear_sum_assignment(-table)
    taken = {clusters[r]: str(tag_names[c]) for r, c in zip(rows, cols)}
    return np.array([taken.get(c, unmatched) for c in labels])


def matched_accuracy(labels: np.ndarray, tags: np.ndarray) -> float:
    """Accuracy after the best one-to-one matching of clusters to tags (Hungarian); unmatched clusters count wrong."""
    return float(np.mean(matched_tags(labels, tags) == np.asarray(tags)))


def nmi(labels: np.ndarray, tags: np.ndarray) -> float:
    return float(normalized_mutual_info_score(tags, labels))


def majority_tags(labels: np.ndarray, tags: np.ndarray) -> dict[int, str]:
    """Each cluster's most common tag (for a scripted operator in benchmarks)."""
    out = {}
    for c in np.unique(labels):
        names, counts = np.unique(tags[labels == c], return_counts=True)
        out[int(c)] = str(names[counts.argmax()])
    return out

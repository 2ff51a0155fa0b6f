"""The operator's ranking draft: one rank per cluster (1 = best; the same rank twice is a tie), with undo.

One click per cluster sets its rank, so ranking K clusters takes K clicks and a submit. The draft turns
into the API's ranking (groups of cluster ids, best first) only when every cluster has a rank; ranks
need not be contiguous (1, 1, 3 means two tied best and one after them).
"""

from __future__ import annotations


class RankingDraft:
    def __init__(self, cluster_ids: list[int], ranking: list[list[int]] | None = None):
        self.cluster_ids = list(cluster_ids)
        self.ranks: dict[int, int | None] = {c: None for c in self.cluster_ids}
        self._history: list[tuple[int, int | None]] = []  # (cluster, its rank before the change)
        if ranking:
            for rank, group in enumerate(ranking, start=1):
                for c in group:
                    if c in self.ranks:
                        self.ranks[c] = rank

    def set_rank(self, cluster_id: int, rank: int) -> None:
        if cluster_id not in self.ranks:
            raise KeyError(f"no cluster {cluster_id} in this model")
        if not 1 <= rank <= len(self.cluster_ids):
            raise ValueError(f"rank must be 1..{len(self.cluster_ids)}")
        if self.ranks[cluster_id] != rank:
            self._history.append((cluster_id, self.ranks[cluster_id]))
            self.ranks[cluster_id] = rank

    def undo(self) -> int | None:
        """Revert the last change; returns the cluster it touched (None when there is nothing to undo)."""
        if not self._history:
            return None
        cluster_id, previous = self._history.pop()
        self.ranks[cluster_id] = previous
        return cluster_id

    @property
    def can_undo(self) -> bool:
        return bool(self._history)

    def unranked(self) -> list[int]:
        return [c for c in self.cluster_ids if self.ranks[c] is None]

    def groups(self) -> list[list[int]]:
        """Ranked clusters grouped by rank, best first (unranked ones left out)."""
        by_rank: dict[int, list[int]] = {}
        for c in self.cluster_ids:
            if self.ranks[c] is not None:
                by_rank.setdefault(self.ranks[c], []).append(c)
        return [sorted(by_rank[r]) for r in sorted(by_rank)]

    def to_ranking(self) -> list[list[int]]:
        missing = self.unranked()
        if missing:
            raise ValueError(f"give every cluster a rank first: {', '.join(map(str, missing))} "
                             f"{'has' if len(missing) == 1 else 'have'} none")
        return self.groups()

    def describe(self) -> str:
        """The current order in one line, e.g. ``3 > 0 = 5 > 1 · unranked: 2, 4``."""
        text = " > ".join(" = ".join(str(c) for c in g) for g in self.groups()) or "nothing ranked yet"
        missing = self.unranked()
        return text + (f" · unranked: {', '.join(map(str, missing))}" if missing else "")

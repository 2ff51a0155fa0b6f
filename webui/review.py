"""The operator's review of an adaptation: accept what PATERN inferred for each new terrain, or put it
elsewhere in the known ranking, or rank one it could not place. Pure bookkeeping, no GUI.

A new cluster's place is a group of the base ranking (0 = tied with the best-ranked known terrains)
or ``len(base)``: below every known terrain. The ranking sent to the server is the base ranking with
each new cluster added to its group (and a last group for those placed below all)."""

from __future__ import annotations


class ReviewDraft:
    def __init__(self, base_ranking: list[list[int]], novel: list[dict]):
        """``novel``: the adaptation report's clusters (``id``, ``inherited``, ``needs_operator``, ...)."""
        self.base = [list(g) for g in base_ranking]
        self.novel = {c["id"]: c for c in novel}
        self.proposed: dict[int, int | None] = {c["id"]: self.group_of(c["inherited"]) for c in novel}
        self.place = dict(self.proposed)

    def group_of(self, known_id: int | None) -> int | None:
        if known_id is None:
            return None
        return next(i for i, g in enumerate(self.base) if known_id in g)

    @property
    def n_places(self) -> int:
        return len(self.base) + 1

    def set_place(self, cluster_id: int, place: int) -> None:
        if cluster_id not in self.novel:
            raise KeyError(f"cluster {cluster_id} is not a new terrain of this adaptation")
        if not 0 <= place < self.n_places:
            raise ValueError(f"place {place} is not among 0..{self.n_places - 1}")
        self.place[cluster_id] = place

    def unplaced(self) -> list[int]:
        return [c for c, p in self.place.items() if p is None]

    @property
    def changed(self) -> bool:
        return self.place != self.proposed

    def to_ranking(self) -> list[list[int]]:
        if self.unplaced():
            raise ValueError(f"cluster(s) {self.unplaced()} still need a place in the ranking")
        groups = [list(g) for g in self.base] + [[]]
        for c, p in sorted(self.place.items()):
            groups[p].append(c)
        return [g for g in groups if g]

    def describe_place(self, cluster_id: int) -> str:
        p = self.place[cluster_id]
        if p is None:
            c = self.novel[cluster_id]
            if c.get("ambiguous"):
                return (f"**needs you**: it feels as much like known cluster {c['nearest_known']} as like "
                        f"{c['runner_up']}, which rank differently; pick its place")
            return "**needs you**: nothing known feels like it; pick its place"
        where = ("below every known terrain" if p == len(self.base)
                 else f"tied with known cluster{'s' if len(self.base[p]) > 1 else ''} "
                      f"{', '.join(map(str, self.base[p]))} (rank {p + 1} of {len(self.base)})")
        how = "as PATERN inferred" if p == self.proposed[cluster_id] else "**your change**"
        return f"{where}, {how}"

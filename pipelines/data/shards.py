"""Contiguous shards of an ordered list of records or jobs (sharded ingestion and evaluation)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Shard:
    """Shard `index` of `count`: the contiguous block of a source's records (in the reader's order)
    that one worker ingests. Concatenating the shards in index order restores the original order."""

    index: int
    count: int

    def __post_init__(self):
        if not (self.count >= 1 and 0 <= self.index < self.count):
            raise ValueError(f"shard {self.index}/{self.count}: need 0 <= index < count")

    @classmethod
    def parse(cls, text: str) -> Shard:
        """'K/N' (0-based K)."""
        try:
            k, n = (int(x) for x in text.split("/"))
        except ValueError:
            raise ValueError(f"shard {text!r}: expected K/N, e.g. 0/4") from None
        return cls(k, n)

    def bounds(self, n_items: int) -> tuple[int, int]:
        base, extra = divmod(n_items, self.count)
        start = self.index * base + min(self.index, extra)
        return start, start + base + (1 if self.index < extra else 0)

    def select(self, items: list) -> list:
        a, b = self.bounds(len(items))
        return list(items[a:b])

    def card(self, n_items: int) -> dict[str, int]:
        a, b = self.bounds(n_items)
        return {"index": self.index, "count": self.count, "first_record": a, "records": b - a, "of": n_items}

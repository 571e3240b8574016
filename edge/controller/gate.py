"""What an operator input is, the gate every input passes before the grammar sees it (right cell, known station,
not a duplicate, not stale), and a pending tool selection. Pure: the controller's clock is passed in."""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

from edge.controller.config import GrammarConfig


@dataclass(frozen=True)
class Input:
    """One operator input, whatever produced it: a recognised gesture or a keyboard command."""

    origin: str  # "gesture" | "keyboard"
    station: str
    seq: int
    what: str  # the gesture label, or the keyboard command's action
    published_us: int  # when the sender published it (its clock)
    tool: int | None = None  # keyboard fetch: the tool the operator keyed


class Gate:
    def __init__(self, cfg: GrammarConfig, cell: str, stations: set[str]):
        self.cfg, self.cell, self.stations = cfg, cell, stations
        self._seen: dict[tuple[str, str], OrderedDict[int, None]] = {}

    def check(self, cell: str, item: Input, now_us: int) -> tuple[str, str] | None:
        """None when `item` may be executed, else (kind, one-line reason) it may not; kind is "refused", "duplicate"
        or "stale". Marks the sequence number seen even when refusing for another reason: a refused event stays
        refused when it arrives again."""
        if cell != self.cell:
            return "refused", f"cell {cell!r} is not this controller's ({self.cell!r})"
        if item.station not in self.stations:
            return "refused", f"station {item.station!r} has no hand-over zone in this cell"
        seen = self._seen.setdefault((item.origin, item.station), OrderedDict())
        if item.seq in seen:
            return "duplicate", f"duplicate: {item.origin} seq {item.seq} from {item.station} was already seen"
        seen[item.seq] = None
        if len(seen) > self.cfg.dedup_window:
            seen.popitem(last=False)
        age_ms = (now_us - item.published_us) / 1000
        if age_ms > self.cfg.max_age_ms:
            return "stale", f"stale: {item.what} published {age_ms:.0f} ms ago (max {self.cfg.max_age_ms:.0f} ms)"
        if age_ms < -self.cfg.max_age_ms:
            # a timestamp from the future means the clocks disagree: the age check above would be meaningless
            return "stale", f"clock skew: {item.what} published {-age_ms:.0f} ms in the future"
        return None

    def forget(self, station: str) -> None:
        """A station's runtime restarted (a new liveliness token): its sequence numbers start again from 0."""
        for key in [k for k in self._seen if k[1] == station]:
            del self._seen[key]


@dataclass(frozen=True)
class Selection:
    """A pending tool selection. Shared by the grammar (gesture selections) and the keyboard (key selections), so
    both expire by the same rule."""

    tool: int
    cause_seq: int | None
    made_us: int
    timeout_s: float

    def expired(self, now_us: int) -> bool:
        return now_us - self.made_us > self.timeout_s * 1e6

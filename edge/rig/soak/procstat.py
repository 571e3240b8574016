"""RSS and CPU of a process from /proc (Linux), with no dependency beyond the standard library."""

from __future__ import annotations

import os
from dataclasses import dataclass

TICKS_PER_S = os.sysconf("SC_CLK_TCK")


@dataclass(frozen=True)
class ProcSample:
    rss_mb: float
    cpu_s: float  # user + system time so far


def sample(pid: int) -> ProcSample | None:
    """RSS (VmRSS) and CPU seconds of `pid`, or None when it is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            rss_kb = next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))
        with open(f"/proc/{pid}/stat") as f:
            # the command name (field 2) may hold spaces: the fields after its closing parenthesis are fixed
            fields = f.read().rsplit(")", 1)[1].split()
        utime, stime = int(fields[11]), int(fields[12])  # fields 14 and 15 of proc(5), counted from 1
    except (OSError, StopIteration, IndexError, ValueError):
        return None
    return ProcSample(rss_kb / 1024, (utime + stime) / TICKS_PER_S)


class CpuMeter:
    """CPU use of a process between two samples, as a percentage of one core."""

    def __init__(self) -> None:
        self._last: tuple[float, float] | None = None  # (wall s, cpu s)

    def percent(self, wall_s: float, s: ProcSample) -> float | None:
        last, self._last = self._last, (wall_s, s.cpu_s)
        if last is None or wall_s <= last[0]:
            return None
        return 100.0 * (s.cpu_s - last[1]) / (wall_s - last[0])

"""The CPU features that decide how ONNX Runtime multiplies int8, and the kernel it takes for u8 x s8.

ORT's CPU library (MLAS) picks its integer kernel at start-up from the CPU's features. For u8 activations times s8
weights (what dynamic quantization makes):
- x86-64 with AMX-INT8, AVX512-VNNI or AVX-VNNI: VPDPBUSD (or AMX tiles): four products summed in int32, exact;
- x86-64 with AVX-512BW or AVX2 but no VNNI: VPMADDUBSW: two adjacent products summed in saturating int16;
- aarch64: widening multiplies or UDOT/SDOT (dotprod) into int32, exact.
A model whose weights can push an adjacent pair past int16 (export.kernels.pair_bounds) computes something else on
the second kind; the probe every model carries (edge.model) shows it on the CPU at hand.
"""

from __future__ import annotations

import logging
import os
import platform
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from edge.errors import InputError

log = logging.getLogger(__name__)

CPUINFO = Path("/proc/cpuinfo")
# the flags (x86, as /proc/cpuinfo spells them) and features (aarch64) that decide the kernel
X86_FLAGS = ("avx2", "fma", "avx512bw", "avx512_vnni", "avx_vnni", "amx_int8")
ARM_FEATURES = ("asimd", "asimddp", "i8mm")  # NEON, dotprod (UDOT/SDOT), int8 matrix multiply


class CpuFeatures(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    machine: str = Field(description="platform.machine(): x86_64, aarch64, ...")
    model_name: str = Field("", description="/proc/cpuinfo's model name (x86) or CPU part (aarch64)")
    flags: dict[str, bool] = Field(description="each deciding flag (X86_FLAGS or ARM_FEATURES): present or not")

    def has(self, flag: str) -> bool:
        return self.flags.get(flag, False)

    def describe(self) -> str:
        """`x86_64: avx2 fma, no avx512bw avx512_vnni avx_vnni amx_int8`: what a failure line names."""
        have = [f for f, on in self.flags.items() if on]
        lack = [f for f, on in self.flags.items() if not on]
        return f"{self.machine}: {' '.join(have) or '-'}" + (f", no {' '.join(lack)}" if lack else "")


def read_features(cpuinfo: Path = CPUINFO, machine: str | None = None) -> CpuFeatures:
    """This CPU's deciding features from /proc/cpuinfo (an unreadable file: every flag absent)."""
    machine = machine or platform.machine()
    try:
        text = cpuinfo.read_text(errors="replace")
    except OSError:
        text = ""
    fields: dict[str, str] = {}
    for line in text.splitlines():
        key, sep, value = line.partition(":")
        if sep and key.strip() not in fields:  # the first CPU speaks for all (the kernel is chosen once)
            fields[key.strip()] = value.strip()
    arm = machine in ("aarch64", "arm64")
    present = set(fields.get("Features" if arm else "flags", "").split())
    wanted = ARM_FEATURES if arm else X86_FLAGS
    name = fields.get("model name") or fields.get("CPU part", "")
    return CpuFeatures(machine=machine, model_name=name, flags={f: f in present for f in wanted})


def u8s8_kernel(cpu: CpuFeatures) -> tuple[str, bool]:
    """(the kernel MLAS takes for u8 x s8 on this CPU, whether its pair sums saturate at int16)."""
    if cpu.machine in ("aarch64", "arm64"):
        return ("neon udot/sdot into int32" if cpu.has("asimddp") else "neon widening multiply into int32"), False
    if cpu.machine not in ("x86_64", "AMD64", "i686", "x86"):
        return f"unknown for {cpu.machine}", False
    if cpu.has("amx_int8"):
        return "amx int8 tiles into int32", False
    if cpu.has("avx512_vnni"):
        return "avx512-vnni vpdpbusd into int32", False
    if cpu.has("avx_vnni"):
        return "avx-vnni vpdpbusd into int32", False
    if cpu.has("avx512bw"):
        return "avx512bw vpmaddubsw, pair sums saturate at int16", True
    if cpu.has("avx2"):
        return "avx2 vpmaddubsw, pair sums saturate at int16", True
    return "sse: widened to int16, pmaddwd into int32", False


@contextmanager
def pinned_thread(cpu: int | None, field: str = "inference_cpu") -> Iterator[int | None]:
    """Pin the calling thread alone to `cpu` (Linux applies sched_setaffinity(0) to the calling thread: threads
    started before keep their cores, threads it starts meanwhile inherit the pin), restore its affinity on the way
    out, and yield the CPU (None: not pinned). The runtime pins its loop after Zenoh's threads have started, so on a
    2-core box the recognizer gets a core of its own while Zenoh's I/O uses both (systemd's CPUAffinity= pins the
    whole process, Zenoh's threads too); the benchmark pins before it starts the loop, everything on one core."""
    if cpu is None:
        yield None
        return
    if cpu not in os.sched_getaffinity(0):
        raise InputError("flags", f"CPU {cpu} is not available to this process "
                                  f"(allowed: {sorted(os.sched_getaffinity(0))})", field=field)
    before = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {cpu})
    log.info("Pinned this thread to CPU %d; threads started before it keep CPUs %s", cpu, sorted(before))
    try:
        yield cpu
    finally:
        os.sched_setaffinity(0, before)

"""The CPU features read from /proc/cpuinfo and the int8 kernel they mean, on the kinds of box an edge may be."""

from __future__ import annotations

import pytest

from edge import cpu

X86 = "processor\t: 0\nmodel name\t: {name}\nflags\t\t: fpu sse2 {flags}\n\nprocessor\t: 1\nflags\t\t: fpu\n"
ARM = "processor\t: 0\nFeatures\t: fp {flags} cpuid\nCPU part\t: 0xd0b\n"


@pytest.mark.parametrize("machine, text, kernel, saturates", [
    ("x86_64", X86.format(name="AMD EPYC 7B13", flags="avx avx2 fma"), "avx2 vpmaddubsw", True),
    ("x86_64", X86.format(name="Xeon Skylake", flags="avx2 fma avx512f avx512bw"), "avx512bw vpmaddubsw", True),
    ("x86_64", X86.format(name="Xeon Ice Lake", flags="avx2 avx512bw avx512_vnni"), "avx512-vnni vpdpbusd", False),
    ("x86_64", X86.format(name="Core i7-12700", flags="avx2 fma avx_vnni"), "avx-vnni vpdpbusd", False),
    ("x86_64", X86.format(name="Xeon Sapphire Rapids", flags="avx2 avx512bw avx512_vnni amx_int8"), "amx", False),
    ("aarch64", ARM.format(flags="asimd asimddp"), "neon udot/sdot", False),
    ("aarch64", ARM.format(flags="asimd"), "neon widening multiply", False),
])
def test_the_kernel_follows_the_features(tmp_path, machine, text, kernel, saturates):
    info = tmp_path / "cpuinfo"
    info.write_text(text)
    features = cpu.read_features(info, machine)
    got, sat = cpu.u8s8_kernel(features)
    assert got.startswith(kernel) and sat is saturates
    assert features.describe().startswith(f"{machine}: ")


def test_only_the_first_cpu_counts_and_an_unreadable_file_reads_as_no_features(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text(X86.format(name="EPYC", flags="avx2 fma"))
    f = cpu.read_features(info, "x86_64")
    assert f.has("avx2") and f.model_name == "EPYC"  # processor 1's bare flags line did not override it
    assert f.describe() == "x86_64: avx2 fma, no avx512bw avx512_vnni avx_vnni amx_int8"
    none = cpu.read_features(tmp_path / "missing", "x86_64")
    assert not any(none.flags.values()) and cpu.u8s8_kernel(none)[1] is False


def test_this_machine_reads():
    f = cpu.read_features()
    assert set(f.flags) in (set(cpu.X86_FLAGS), set(cpu.ARM_FEATURES))

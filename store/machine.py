"""What machine this is, as far as speed goes: the CPU, its vector extensions, and what torch and ONNX
Runtime make of it. Benchmarks stamp their figures with it; the service keys its serving timings by it
(timings measured on another CPU, or under another torch, are measured again)."""

from __future__ import annotations

import hashlib
import json
import os
import platform
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

# The extensions that decide how fast the encoder's convolutions run (x86 and Arm names as /proc/cpuinfo
# gives them): float32 width (AVX2/FMA, AVX-512), int8 dot products (VNNI), bfloat16 and matrix tiles.
SPEED_FLAGS = ("sse4_2", "avx", "avx2", "fma", "f16c", "avx512f", "avx512bw", "avx512vl", "avx512_vnni", "avx_vnni",
               "avx512_bf16", "amx_tile", "amx_int8", "asimd", "asimddp", "sve", "i8mm", "bf16")
RUNTIME_PACKAGES = ("torch", "onnxruntime")


def _cpuinfo() -> list[str]:
    try:
        return Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return []


def cpu_model() -> str:
    for line in _cpuinfo():
        if line.startswith(("model name", "Model")):
            return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def vector_extensions() -> list[str]:
    """The ``SPEED_FLAGS`` this CPU reports, in that order."""
    for line in _cpuinfo():
        if line.startswith(("flags", "Features")):
            have = set(line.split(":", 1)[1].split())
            return [f for f in SPEED_FLAGS if f in have]
    return []


def _version(name: str) -> str | None:
    try:
        return version(name)
    except PackageNotFoundError:
        return None


def describe_machine() -> dict:
    """CPU model, cores, vector extensions; with torch loaded, its CPU capability (the kernels it dispatches
    to), threads and quantised engines; the runtimes' versions."""
    out: dict = {"cpu_model": cpu_model(), "cores": os.cpu_count(), "arch": platform.machine(),
                 "vector_extensions": vector_extensions(),
                 "runtimes": {name: _version(name) for name in RUNTIME_PACKAGES}}
    torch = sys.modules.get("torch")  # only if the caller uses it: describing must not import torch
    if torch is not None:
        out["torch_cpu_capability"] = torch.backends.cpu.get_cpu_capability()
        out["torch_threads"] = int(torch.get_num_threads())
        out["quantized_engines"] = list(torch.backends.quantized.supported_engines)
    return out


def machine_fingerprint() -> str:
    """12 hex digits naming the CPU, core count, extensions and runtime versions (what serving speed hangs on)."""
    d = describe_machine()
    key = {k: d[k] for k in ("cpu_model", "cores", "arch", "vector_extensions", "runtimes")}
    return hashlib.sha1(json.dumps(key, sort_keys=True).encode()).hexdigest()[:12]

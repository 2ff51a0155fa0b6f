"""How a visual encoder runs when it serves costs: every way this machine offers is measured once, and the
fastest one that keeps the representation is chosen.

Paths: ``float32`` (torch, BatchNorm folded, channels_last); ``int8-<engine>`` for each of torch's quantised
engines this CPU runs (x86, fbgemm, onednn; qnnpack off x86), calibrated on the model's own patches; and
``onnxruntime-float32`` where ONNX Runtime is installed. Which is fastest hinges on the CPU, not on the
network: on an EPYC with AVX-512 VNNI int8 is 3 to 4 times faster than float32, on an AVX2-only EPYC int8
with fbgemm is slower than float32 (issue 28), so nothing here assumes one instruction set. A path serves
only if its representations keep a median cosine of at least ``MIN_COSINE`` to the float32 encoder's on
the calibration patches (the terrain costs are a function of the representation).

Speed depends on the architecture and the batch, not on the weights: a ``SpeedTable`` remembers the
timings per (architecture, batch), so the second model of an architecture a process loads pays only for
building its fastest path and checking its cosine.
"""

from __future__ import annotations

import copy
import logging
import platform
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch import Tensor, nn

from .config import INT8_ENGINES, SERVING_PATHS
from .encoders import fold_batchnorm, prepare_patches

log = logging.getLogger(__name__)

MIN_COSINE = 0.999
Encoder = Callable[[Tensor], Tensor]  # float patches [N, 3, 64, 64] -> representations [N, D]


@dataclass
class PathMeasure:
    """One serving path on this machine: its median time on a batch, its fidelity, and why it was left out."""

    name: str
    p50_ms: float | None = None
    cosine: float | None = None
    note: str = ""  # why it cannot serve ("" when it can)


@dataclass
class ServingReport:
    """What was measured at load and what serves."""

    chosen: str
    reason: str
    batch: int
    paths: list[PathMeasure] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class SpeedTable:
    """Median milliseconds per serving path, per (architecture, batch size), on one machine: measured once
    (the service keeps it in its data directory, keyed by the machine, ``store.machine``)."""

    timings: dict[tuple[str, int], dict[str, float]] = field(default_factory=dict)

    def to_json(self) -> list[dict]:
        return [{"arch": arch, "batch": batch, "p50_ms": t} for (arch, batch), t in self.timings.items()]

    @staticmethod
    def from_json(entries: list[dict]) -> SpeedTable:
        return SpeedTable({(str(e["arch"]), int(e["batch"])): {str(k): float(v) for k, v in e["p50_ms"].items()}
                           for e in entries})


def architecture_key(visual: nn.Module) -> str:
    return f"{type(visual).__name__}:{getattr(visual, 'arch', '')}"


def available_paths() -> list[str]:
    """The serving paths this machine and install offer, float32 first."""
    engines = set(torch.backends.quantized.supported_engines)
    x86 = platform.machine().lower() in ("x86_64", "amd64", "i686", "i386")
    paths = ["float32"] + [f"int8-{e}" for e in INT8_ENGINES if e in engines and not (x86 and e == "qnnpack")]
    try:
        import onnxruntime  # noqa: F401
        paths.append("onnxruntime-float32")
    except ImportError:
        pass
    return paths


def float32_encoder(visual: nn.Module) -> Encoder:
    """BatchNorm folded into the convolutions, weights channels_last (as ``prepare_patches`` lays inputs)."""
    # torch's stubs give Module.to no memory_format keyword; Module.to takes it (and converts 4-d parameters)
    return fold_batchnorm(visual.eval()).to(memory_format=torch.channels_last)  # type: ignore[call-overload]


def int8_encoder(visual: nn.Module, calibration: np.ndarray, engine: str = "x86") -> Encoder:
    """An int8 copy (FX graph mode): convolutions, BatchNorm and ReLU fused, weights per channel, activation
    ranges observed on ``calibration`` (uint8 ``[N, 64, 64, 3]``, a few hundred of the model's own training
    views from where it will serve: PATERN+ adapted to a night world and calibrated on its day-and-night
    set costs night pebble pavement 0.40 and night marble rocks 0.45; calibrated on the night adaptation
    set, 0.18 and 0.63, as in float32). Packed for ``engine``, which is also made torch's engine."""
    from torch.ao.quantization import get_default_qconfig_mapping
    from torch.ao.quantization.quantize_fx import convert_fx, prepare_fx
    torch.backends.quantized.engine = engine
    float_model = copy.deepcopy(visual).eval()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # FX's notices about its own API
        prepared = prepare_fx(float_model, get_default_qconfig_mapping(engine), (prepare_patches(calibration[:8]),))
        with torch.no_grad():
            for i in range(0, len(calibration), 64):
                prepared(prepare_patches(calibration[i:i + 64]))
        return convert_fx(prepared)


class OnnxRuntimeEncoder:
    """The float32 encoder exported to ONNX and run by ONNX Runtime's CPU provider (as many threads as torch
    is given: the inference pool sets torch's share per query, and a session's pool is fixed, so it uses
    the machine's cores; ``intra_op`` fixes it)."""

    def __init__(self, visual: nn.Module, intra_op: int | None = None):
        import io

        import onnxruntime as ort
        folded = fold_batchnorm(visual.eval())
        buf = io.BytesIO()
        example = torch.zeros(2, 3, 64, 64)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notice
            torch.onnx.export(folded, (example,), buf,  # type: ignore[arg-type]  # a file object is taken
                              input_names=["x"], output_names=["z"], dynamic_axes={"x": {0: "n"}, "z": {0: "n"}},
                              dynamo=False)
        options = ort.SessionOptions()
        options.intra_op_num_threads = intra_op or torch.get_num_threads()
        options.inter_op_num_threads = 1
        options.log_severity_level = 3  # its own warnings are about graph rewrites, not errors
        self.session = ort.InferenceSession(buf.getvalue(), options, providers=["CPUExecutionProvider"])

    def __call__(self, x: Tensor) -> Tensor:
        z = self.session.run(None, {"x": np.ascontiguousarray(x.numpy())})[0]
        return torch.from_numpy(z)


def build_path(name: str, visual: nn.Module, calibration: np.ndarray | None) -> Encoder:
    """The encoder of serving path ``name`` (see ``SERVING_PATHS``)."""
    if name == "float32":
        return float32_encoder(visual)
    if name.startswith("int8-"):
        if calibration is None or not len(calibration):
            raise ValueError("an int8 path needs calibration patches")
        return int8_encoder(visual, calibration, name.removeprefix("int8-"))
    if name == "onnxruntime-float32":
        return OnnxRuntimeEncoder(visual)
    raise ValueError(f"serving path must be one of {SERVING_PATHS}, got {name!r}")


@torch.no_grad()
def encode_with(encoder: Encoder, patches: np.ndarray, batch: int = 512) -> np.ndarray:
    """Representations ``[N, D]`` of uint8 patches ``[N, 64, 64, 3]`` through a serving encoder, batched."""
    out = [encoder(prepare_patches(patches[i:i + batch])).float().numpy() for i in range(0, len(patches), batch)]
    return np.concatenate(out)


@torch.no_grad()
def median_cosine(encoder: Encoder, reference: Tensor, x: Tensor) -> float:
    z = encoder(x).float()
    return float(torch.nn.functional.cosine_similarity(z, reference, dim=1).median())


@torch.no_grad()
def time_paths(encoders: dict[str, Encoder], x: Tensor, rounds: int = 3, per_round: int = 3,
               keep_within: float = 1.5) -> dict[str, float]:
    """Median milliseconds of each encoder on ``x``. The encoders take turns, so that a busy moment of a
    shared machine falls on all of them rather than on whichever ran then; after the first round only
    those within ``keep_within`` times the fastest median go on being timed (the rest cannot win)."""
    for enc in encoders.values():
        enc(x)  # warm-up: first-call allocation and packing
    times: dict[str, list[float]] = {name: [] for name in encoders}
    for r in range(rounds):
        medians = {name: float(np.median(t)) for name, t in times.items() if t}
        best = min(medians.values(), default=float("inf"))
        for name, enc in encoders.items():
            if r and medians[name] > keep_within * best:
                continue
            for _ in range(per_round):
                t0 = time.perf_counter()
                enc(x)
                times[name].append((time.perf_counter() - t0) * 1000)
    return {name: float(np.median(t)) for name, t in times.items()}


def choose_serving(visual: nn.Module, calibration: np.ndarray | None, path: str = "auto", batch: int = 86,
                   speeds: SpeedTable | None = None, min_cosine: float = MIN_COSINE,
                   check_all: bool = False) -> tuple[Encoder, ServingReport]:
    """The encoder that serves ``visual`` and what was measured to pick it.

    path: "auto" (the fastest available path whose median cosine to float32 on ``calibration`` is at least
    ``min_cosine``) or one of ``SERVING_PATHS`` (served as asked; an unavailable one is an error).
    batch: patches per timed call (86: one 6 x 6 m costmap). Without calibration only float32 serves.
    check_all: the cosine of every path, not only of those tried fastest first until one keeps it.
    """
    if path != "auto":
        offered = available_paths()
        if path not in offered:
            raise ValueError(f"serving path {path!r} is not available here (available: {', '.join(offered)})")
        return build_path(path, visual, calibration), ServingReport(path, "asked for", batch)
    reference_model = float32_encoder(visual)
    if calibration is None or not len(calibration):
        return reference_model, ServingReport("float32", "no calibration patches to check another path on", batch,
                                              [PathMeasure("float32")])
    x_check = prepare_patches(calibration)
    with torch.no_grad():
        reference = reference_model(x_check).float()
    x_time = prepare_patches(np.resize(calibration, (batch, *calibration.shape[1:])))
    key = (architecture_key(visual), batch)
    measures = {name: PathMeasure(name) for name in available_paths()}
    built: dict[str, Encoder] = {"float32": reference_model}
    measures["float32"].cosine = 1.0

    def build(name: str, check: bool = True) -> Encoder | None:
        if name not in built:
            try:
                built[name] = build_path(name, visual, calibration)
            except Exception as err:  # an engine or exporter this model's layers do not suit: not a serving path
                measures[name].note = f"failed to build: {type(err).__name__}: {str(err)[:200]}"
                log.warning("serving path %s cannot serve %s: %s", name, key[0], measures[name].note)
                return None
        if check and measures[name].cosine is None:
            cosine = measures[name].cosine = median_cosine(built[name], reference, x_check)
            if cosine < min_cosine:
                measures[name].note = f"median cosine {cosine:.5f} < {min_cosine}"
        return built[name]

    timings = speeds.timings.get(key) if speeds is not None else None
    if timings is None:
        for name in measures:
            build(name, check=check_all)
        timings = time_paths({n: e for n, e in built.items()}, x_time)
        if speeds is not None:
            speeds.timings[key] = timings
        reused = ""
    else:
        reused = " (timings measured earlier on this machine)"
    for name, ms in timings.items():
        measures[name].p50_ms = ms
    for name in sorted(timings, key=timings.__getitem__):
        # Fastest first; a path not yet built for these weights is built and checked now.
        if name in measures and build(name) is not None and not measures[name].note:
            fastest = name
            break
    else:
        fastest = "float32"
    if fastest.startswith("int8-"):
        torch.backends.quantized.engine = fastest.removeprefix("int8-")  # building others may have moved it
    base = timings.get("float32")
    reason = (f"fastest of {len(timings)} measured on {batch} patches{reused}: {timings[fastest]:.1f} ms"
              + (f" against float32's {base:.1f} ms" if base and fastest != "float32" else "")
              + f", median cosine {measures[fastest].cosine:.5f}")
    report = ServingReport(fastest, reason, batch, list(measures.values()))
    return built[fastest], report

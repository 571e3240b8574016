"""The model contract and the ONNX Runtime session. Everything about a model (input, classes, window, stride, frame
rate, normalisation, thresholds, decoder settings, provenance) is read from the model file's metadata, so nothing is
configured twice and a model can never be run with another model's settings.
"""

from __future__ import annotations

import base64
import hashlib
import json
import logging
import zlib
from pathlib import Path
from typing import Literal

import numpy as np
import onnxruntime as ort
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from edge import cpu, features, skeleton, vocabulary
from edge.config import Config
from edge.decoder import DecoderConfig
from edge.errors import InputError
from edge.wire import Probability

log = logging.getLogger(__name__)

METADATA_KEY = "gesturelink"
CONTRACT_VERSION = 1
INPUT_NAME = "windows"
OUTPUT_NAME = "probabilities"
# A streaming model's graph (contract kind "stream"): one stride of frames in, with the cached tokens of the frames
# before them, the window's probabilities and the new frames' tokens out (export.model.StreamStep).
STREAM_INPUTS = ("frames", "cache", "palm")
STREAM_OUTPUTS = ("probabilities", "tokens")
MAX_WINDOW = 1000  # frames: 20 s at 50 Hz, ten times the longest SHREC'21 gesture
# The shipped models are package data: edge/models is the checkout's models/ (a link), and in a wheel the files
# themselves, so a source checkout, an editable install and `pip install gesturelink` all find them here.
SHIPPED_MODELS = Path(__file__).resolve().parent / "models"
DEFAULT_MODEL = SHIPPED_MODELS / "gesture.int8.onnx"


class OrtConfig(Config):
    intra_op_threads: int = Field(
        1, ge=1, le=16, description="threads per operator: 1 on a 2-core box shared with Zenoh and pybullet"
    )
    allow_spinning: bool = Field(
        False, description="busy-wait between ops: faster alone, but spinning threads gave 4.5 ms p99 spikes when shared"
    )
    graph_optimization: str = Field("all", pattern="^(basic|extended|all)$", description="ORT graph optimisation level")


PROBE_TOLERANCE = 0.05  # probability: what an int8 file may differ from fp32 on validation windows (issue 26)
PROBE_UNIT_M = 5e-4  # m: the probe's positions are stored as int16 steps of 0.5 mm


class Probe(BaseModel):
    """A few seconds of a real hand and the probabilities the fp32 model gives on them: a load on a CPU whose
    arithmetic differs (a saturating int8 kernel, a broken build, edited weights) shows as a difference."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    frames: str = Field(description="base64 of zlib of int16 (T, 20, 3) positions in steps of PROBE_UNIT_M, each "
                                    "frame's difference to the one before (the first: to `origin`)")
    num_frames: int = Field(gt=0, le=MAX_WINDOW * 4, description="T")
    origin: list[float] = Field(min_length=3, max_length=3, description="m: where the first frame's steps start")
    ends: list[int] = Field(min_length=1, description="1-based frames ending the windows checked")
    probabilities: list[list[Probability]] = Field(description="fp32 ONNX Runtime's, per window in `ends`")
    tolerance: Probability = Field(PROBE_TOLERANCE, description="largest |p - fp32| that passes")

    def positions(self) -> np.ndarray:
        steps = np.frombuffer(zlib.decompress(base64.b64decode(self.frames)), dtype="<i2")
        steps = steps.reshape(self.num_frames, skeleton.NUM_JOINTS, 3).astype(np.int64)
        return (np.cumsum(steps, axis=0) * PROBE_UNIT_M + np.asarray(self.origin)).astype(np.float32)


def encode_positions(positions: np.ndarray) -> dict:
    """The `frames`, `num_frames` and `origin` of a Probe from (T, 20, >=3) positions in metres (rounded to
    PROBE_UNIT_M: the probe's reference must be computed on `Probe.positions()`, not on the original)."""
    pos = np.asarray(positions, dtype=np.float64)[..., :3]
    origin = np.round(pos[0, 0] / PROBE_UNIT_M) * PROBE_UNIT_M
    ticks = np.round((pos - origin) / PROBE_UNIT_M).astype(np.int64)
    steps = np.diff(ticks, axis=0, prepend=np.zeros_like(ticks[:1]))
    if np.abs(steps).max() > np.iinfo(np.int16).max:
        raise ValueError("a probe frame moves more than 16 m from the one before")
    data = base64.b64encode(zlib.compress(steps.astype("<i2").tobytes(), 9)).decode()
    return {"frames": data, "num_frames": len(pos), "origin": origin.tolist()}


class ModelContract(BaseModel):
    """What the model file promises: written by export, read by every consumer. Every number is finite and in range:
    a model's metadata is input like any other file."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    contract_version: Literal[1] = CONTRACT_VERSION
    kind: Literal["window", "stream"] = Field("window", description="window: a whole window in, its probabilities "
                                              "out; stream: `stride` new frames and the cached tokens in")
    token_dim: int = Field(0, ge=0, le=4096, description="stream: width of a frame's cached token")
    model_id: str = Field(min_length=1, max_length=128, description="as every GestureEvent carries it (wire: 128)")
    input_name: str = INPUT_NAME
    input_shape: list[int | str] = Field(description="['batch', window, joints, channels]")
    output_name: str = OUTPUT_NAME
    classes: list[str]
    joints: list[str]
    window: int = Field(gt=0, le=MAX_WINDOW, description="frames per window")
    stride: int = Field(gt=0, le=MAX_WINDOW, description="frames between windows")
    frame_rate_hz: float = Field(gt=0, le=1000, description="the rate the model's frames are at; sources are "
                                                           "resampled to it (a Leap streams at 15-120 Hz)")
    normalisation: dict
    thresholds: list[Probability] = Field(description="per class, in `classes` order: what the runtime applies")
    alpha: list[Probability] = Field(description="the published alpha(C), mean probability of correct windows")
    decoder: DecoderConfig
    training: dict = Field(default_factory=dict, description="data, split, epochs, seed, git revision")
    quantization: str = Field("fp32", description="how the weights are stored: fp32, or the int8 recipe's name")
    probe: Probe | None = Field(None, description="a short real recording and the fp32 file's probabilities on it, "
                                                 "checked at every load on the CPU at hand")

    def check_compatible(self, path: str | Path) -> None:
        """Refuse a model whose classes, joints or features differ from this runtime's."""
        for what, theirs, ours in (
            ("classes", self.classes, list(vocabulary.CLASSES)),
            ("joints", self.joints, list(skeleton.JOINTS)),
            ("normalisation.version", self.normalisation.get("version"), features.VERSION),
        ):
            if theirs != ours:
                raise InputError(path, f"model metadata {what} {theirs!r} does not match this runtime's {ours!r}")
        if len(self.thresholds) != len(self.classes):
            raise InputError(path, f"{len(self.thresholds)} thresholds for {len(self.classes)} classes")
        if self.kind == "stream":
            if self.token_dim < 1:
                raise InputError(path, "a stream model needs its token width", field="metadata token_dim")
            if self.window % self.stride:
                raise InputError(path, f"stride {self.stride} does not divide the window {self.window}: the "
                                       "stream's steps would not land on the window schedule", field="metadata stride")


def file_sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def parse_contract(path: str | Path, metadata: dict[str, str]) -> ModelContract:
    if METADATA_KEY not in metadata:
        raise InputError(path, f"not a gesturelink model: no '{METADATA_KEY}' metadata")
    try:
        contract = ModelContract.model_validate_json(metadata[METADATA_KEY])
    except ValidationError as e:
        err = e.errors()[0]
        where = ".".join(str(p) for p in err["loc"])
        raise InputError(path, err["msg"], field=f"metadata {where}") from None
    contract.check_compatible(path)
    return contract


class OnnxModel:
    """An ONNX Runtime CPU session over a gesturelink model, with its contract."""

    def __init__(self, path: str | Path, cfg: OrtConfig | None = None, check: bool = True):
        """Open the file, read and check its contract and graph, and (with `check`) run its probe on this CPU: a
        probe that disagrees with fp32 raises ModelCheckError (load_model falls back to the fp32 file then)."""
        self.path = Path(path)
        cfg = cfg or OrtConfig()
        if not self.path.is_file():
            raise InputError(self.path, "model file not found")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = cfg.intra_op_threads
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.add_session_config_entry("session.intra_op.allow_spinning", "1" if cfg.allow_spinning else "0")
        opts.graph_optimization_level = {
            "basic": ort.GraphOptimizationLevel.ORT_ENABLE_BASIC,
            "extended": ort.GraphOptimizationLevel.ORT_ENABLE_EXTENDED,
            "all": ort.GraphOptimizationLevel.ORT_ENABLE_ALL,
        }[cfg.graph_optimization]
        try:
            self.session = ort.InferenceSession(str(self.path), opts, providers=["CPUExecutionProvider"])
        except Exception as e:  # ORT raises its own types for a corrupt or non-ONNX file
            raise InputError(self.path, f"not a loadable ONNX model: {str(e).splitlines()[0][:200]}") from None
        meta = self.session.get_modelmeta().custom_metadata_map
        self.contract = parse_contract(self.path, meta)
        check_graph(self.path, self.session, self.contract)
        self.sha256 = file_sha256(self.path)
        self.thresholds = np.asarray(self.contract.thresholds, dtype=np.float32)
        self.check = check_model(self) if check else None
        log.info("Loaded model %s (%s, sha256 %s..., W=%d stride=%d %.0f Hz, %d intra-op thread(s))",
                 self.contract.model_id, self.path, self.sha256[:12], self.contract.window, self.contract.stride,
                 self.contract.frame_rate_hz, cfg.intra_op_threads)

    def infer(self, windows: np.ndarray) -> np.ndarray:
        """(B, W, 20, 9) float32 window features -> (B, 18) probabilities (a window model)."""
        return self.session.run([self.contract.output_name], {self.contract.input_name: windows})[0]

    def step(self, frames: np.ndarray, cache: np.ndarray, palm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One stride of a stream model: frames (1, S, 20, 9) per-frame features of the S newest frames, cache
        (1, W, d) the tokens of the W frames before them, palm (1, W, 3) channels 6-8 of the window's frames ->
        probabilities (1, 18) of the window ending at the newest frame, and the new frames' tokens (1, S, d)."""
        probs, tokens = self.session.run(list(STREAM_OUTPUTS), dict(zip(STREAM_INPUTS, (frames, cache, palm))))
        return probs, tokens


class StreamState:
    """A stream model's state over one stream: the tokens and palm positions of the last W frames (each written
    twice, W apart, so the last W are one contiguous slice) and the frames of the stride in progress."""

    def __init__(self, model: OnnxModel):
        c = model.contract
        if c.kind != "stream":
            raise ValueError(f"{model.path}: a {c.kind} model, not a stream model")
        self.model, self.window, self.stride = model, c.window, c.stride
        self._tokens = np.zeros((2 * c.window, c.token_dim), dtype=np.float32)
        self._palm = np.zeros((2 * c.window, 3), dtype=np.float32)
        self._pending = np.zeros((1, c.stride, skeleton.NUM_JOINTS, features.CHANNELS), dtype=np.float32)
        self.reset()

    def reset(self) -> None:
        self._count = 0  # frames pushed since the start (or the last reset)

    def push(self, feats: np.ndarray) -> np.ndarray | None:
        """One frame's (20, 9) features; the probabilities of the window ending at it when one is due, else None.
        A step runs every `stride` frames from the first; its probabilities count once W frames are in (before
        that, the tokens it returns are all it is for)."""
        W, S = self.window, self.stride
        k = self._count % S
        self._pending[0, k] = feats
        slot = self._count % W
        self._palm[slot] = self._palm[slot + W] = feats[0, 6:9]
        self._count += 1
        if k != S - 1:
            return None
        start = self._count % W  # the window's first frame in the ring: frames count-W+1 .. count
        cache_start = (self._count - S) % W  # the cache: the W frames before the S new ones
        probs, tokens = self.model.step(self._pending, self._tokens[None, cache_start : cache_start + W],
                                        self._palm[None, start : start + W])
        for j in range(S):
            slot = (self._count - S + j) % W
            self._tokens[slot] = self._tokens[slot + W] = tokens[0, j]
        return probs[0] if self._count >= W else None


class ModelCheckError(InputError):
    """The model's probe disagrees with its fp32 reference on this CPU: the model is refused."""

    def __init__(self, path: str | Path, check: "ModelCheck"):
        self.check = check
        super().__init__(path, check.line())


class ModelCheck(BaseModel):
    """What the load-time check found: the probe's largest difference to fp32 on this CPU, and what decides it."""

    model_config = ConfigDict(extra="forbid")

    verdict: Literal["pass", "fail", "no probe"]
    max_diff: float | None = Field(description="probability: the largest |p - fp32| over the probe's windows")
    tolerance: float = Field(description="probability: the largest that passes")
    windows: int = Field(ge=0, description="probe windows run")
    cpu: str = Field(description="the deciding CPU features (edge.cpu)")
    kernel: str = Field(description="the integer kernel ONNX Runtime takes for this model on this CPU")
    quantization: str
    fallback_from: str | None = Field(None, description="the int8 file refused in favour of this one")
    fallback_reason: str | None = None

    def short(self) -> str:
        """The verdict as status and heartbeat carry it."""
        if self.fallback_from:
            return f"fp32 fallback ({Path(self.fallback_from).name} failed its probe)"
        return self.verdict if self.max_diff is None else f"{self.verdict} {self.max_diff:.2g}"

    def line(self) -> str:
        if self.verdict == "no probe":
            return f"model check: no probe in this file ({self.quantization}); nothing to check on {self.cpu}"
        word = "passed" if self.verdict == "pass" else "FAILED"
        return (f"model check {word} on this CPU ({self.cpu}; int8 kernel: {self.kernel}): {self.quantization} "
                f"probabilities differ from fp32 by {self.max_diff:.3g} on {self.windows} probe windows (tolerance "
                f"{self.tolerance:g})" + ("" if self.verdict == "pass" else ", refusing the model"))


def probe_probabilities(model: OnnxModel, probe: Probe) -> np.ndarray:
    """(len(probe.ends), classes): the model's probabilities on the probe, run as the recognizer runs it."""
    ff = features.frame_features(probe.positions())
    c = model.contract
    if set(probe.ends) - set(features.window_ends(len(ff), c.window, c.stride).tolist()):
        raise InputError(model.path, f"probe ends {probe.ends} are not on the model's window schedule",
                         field="metadata probe.ends")
    if c.kind == "window":  # one window per call, as the recognizer calls it (int8: one activation scale a call)
        x = features.windows_at(ff, probe.ends, c.window)
        return np.concatenate([model.infer(x[i : i + 1]) for i in range(len(x))])
    state, got = StreamState(model), {}
    for t in range(len(ff)):
        if (p := state.push(ff[t])) is not None:
            got[t + 1] = p
    return np.stack([got[e] for e in probe.ends])


def check_model(model: OnnxModel) -> ModelCheck:
    """Run the model's probe on this CPU; a difference beyond its tolerance raises ModelCheckError."""
    features_ = cpu.read_features()
    kernel, _ = cpu.u8s8_kernel(features_)
    q = model.contract.quantization
    if "u8u8" in q:  # u8 weights: MLAS's U8U8 kernel widens to int16 and sums pairs in int32 on every CPU
        kernel = f"u8u8, int32 sums on every CPU (u8s8 here: {kernel})"
    elif not q.startswith("int8"):
        kernel = f"none, {q} (u8s8 here: {kernel})"
    probe = model.contract.probe
    base = {"cpu": features_.describe(), "kernel": kernel, "quantization": q}
    if probe is None:
        return ModelCheck(verdict="no probe", max_diff=None, tolerance=PROBE_TOLERANCE, windows=0, **base)
    if len(probe.probabilities) != len(probe.ends) or any(len(p) != len(model.contract.classes)
                                                          for p in probe.probabilities):
        raise InputError(model.path, "probe probabilities do not match its ends and classes",
                         field="metadata probe.probabilities")
    diff = float(np.abs(probe_probabilities(model, probe) - np.asarray(probe.probabilities)).max())
    ok = bool(diff <= probe.tolerance)  # a NaN fails too
    result = ModelCheck(verdict="pass" if ok else "fail", max_diff=diff, tolerance=probe.tolerance,
                        windows=len(probe.ends), **base)
    if not ok:
        raise ModelCheckError(model.path, result)
    return result


def check_file(path: str | Path, cfg: OrtConfig | None = None) -> tuple[ModelContract, ModelCheck]:
    """The file's contract and its check on this CPU, passed or failed (a malformed file still raises)."""
    try:
        model = OnnxModel(path, cfg)
        return model.contract, model.check
    except ModelCheckError as e:
        return OnnxModel(path, cfg, check=False).contract, e.check


def fp32_sibling(path: str | Path) -> Path | None:
    """gesture.int8.onnx -> gesture.onnx beside it, when there is one."""
    path = Path(path)
    if ".int8" not in path.name:
        return None
    other = path.with_name(path.name.replace(".int8", "", 1))
    return other if other.is_file() else None


def load_model(path: str | Path, cfg: OrtConfig | None = None) -> OnnxModel:
    """The model at `path`; one that fails its check on this CPU is refused for the fp32 file beside it (and the
    returned model's `check` says so), or, with none there, the ModelCheckError stands."""
    try:
        return OnnxModel(path, cfg)
    except ModelCheckError as e:
        fp32 = fp32_sibling(path)
        if fp32 is None:
            raise
        log.error("%s; falling back to %s", e, fp32)
        model = OnnxModel(fp32, cfg)
        model.check = model.check.model_copy(update={"fallback_from": str(path), "fallback_reason": str(e)})
        return model


def check_graph(path: str | Path, session: ort.InferenceSession, contract: ModelContract) -> None:
    """Refuse, at load and before anything is declared on the bus, a graph that disagrees with its own contract.
    A window model: one input `windows` float32 [batch, window, 20, 9], one output `probabilities` float32
    [batch, classes]. A stream model: inputs frames [1, stride, 20, 9], cache [1, window, d], palm [1, window, 3];
    outputs probabilities [1, classes], tokens [1, stride, d]. Without this a wrong window fails inside ORT at the
    first inference, and an extra output is silently ignored."""
    J, C, W, d = len(contract.joints), features.CHANNELS, contract.window, contract.token_dim
    if contract.kind == "window":
        expect = {"input": {contract.input_name: ["batch", W, J, C]},
                  "output": {contract.output_name: ["batch", len(contract.classes)]}}
    else:
        S = contract.stride
        expect = {"input": dict(zip(STREAM_INPUTS, ([1, S, J, C], [1, W, d], [1, W, 3]))),
                  "output": dict(zip(STREAM_OUTPUTS, ([1, len(contract.classes)], [1, S, d])))}
    for kind, args in (("input", session.get_inputs()), ("output", session.get_outputs())):
        names = [a.name for a in args]
        if names != list(expect[kind]):
            raise InputError(path, f"graph {kind}s {names} do not match the contract's {list(expect[kind])}")
        for arg in args:
            dims = expect[kind][arg.name]
            if arg.type != "tensor(float)":
                raise InputError(path, f"graph {kind} {arg.name!r} is {arg.type}, the contract says tensor(float)")
            got = [d if isinstance(d, int) else "batch" for d in arg.shape]
            if len(got) != len(dims) or got[1:] != dims[1:]:  # the leading (batch) axis may be fixed or free
                field = ("metadata input_shape" if kind == "input" else "metadata classes") \
                    if contract.kind == "window" else "metadata window, stride, token_dim"
                raise InputError(path, f"graph {kind} {arg.name!r} has shape {list(arg.shape)}, the contract says "
                                       f"{dims}", field=field)


def contract_json(contract: ModelContract) -> str:
    return json.dumps(contract.model_dump(mode="json"), separators=(",", ":"))

"""The model contract and the ONNX Runtime session. Everything about a model (input, classes, window, stride, frame
rate, normalisation, thresholds, decoder settings, provenance) is read from the model file's metadata, so nothing is
configured twice and a model can never be run with another model's settings.
"""

from __future__ import annotations

import hashlib
import json
import logging
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import onnxruntime as ort
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from edge import features, skeleton, vocabulary
from edge.config import Config
from edge.decoder import DecoderConfig
from edge.errors import InputError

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
Probability = Annotated[float, Field(ge=0.0, le=1.0)]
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
    quantization: str = "fp32"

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

    def __init__(self, path: str | Path, cfg: OrtConfig | None = None):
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

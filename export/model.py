"""The recognizer: a spatial graph convolution over the hand inside each frame (S-GCN), then a transformer encoder
across time, global pooling and a classifier over the 17 gestures plus "no gesture".

One token per frame: the graph convolution runs on every frame, its joint features are flattened into the frame's
token, and attention runs over the W frame tokens (the public reference code of this family attends across joints
within a frame instead; that is the bug this design avoids). A window costs ~19 M multiply-adds.

Streaming (`ModelConfig.streaming`, the default): the graph convolution sees only what belongs to its own frame (the
hand's shape and its joints' velocities, channels 0-5), and the palm trajectory relative to the window's last frame
(channels 6-8) enters each token through a linear map after it. A frame's token then never changes while the frame
is in the window, so a live stream computes it once per frame and caches it, and only the temporal encoder runs at
every stride (`StreamStep`). `streaming=False` is the first release's network, where the trajectory went through the
graph convolution and every window had to be computed whole.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from edge import features, skeleton, vocabulary


@dataclass
class ModelConfig:
    window: int = 40  # frames per window at 50 Hz (0.8 s): covers a whole short gesture, most of a long one
    in_channels: int = features.CHANNELS  # relative position, velocity, trajectory
    max_hop: int = 2  # graph partitions: self, neighbours, neighbours of neighbours
    gcn_channels: tuple[int, ...] = (32, 48)  # two S-GCN layers
    d_model: int = 64  # token width
    heads: int = 8  # as published
    layers: int = 6  # as published
    ffn: int = 128  # feed-forward width (2 x d_model keeps the encoder cheap on 2 cores)
    dropout: float = 0.1
    classes: int = len(vocabulary.CLASSES)
    streaming: bool = True  # frame tokens independent of the window (see the module docstring)

    def to_dict(self) -> dict:
        return asdict(self)


class SpatialGraphConv(nn.Module):
    """Graph convolution over the joints of each frame: sum_k (A_k * M_k) X W_k, with learnable edge importance M."""

    def __init__(self, adjacency: torch.Tensor, c_in: int, c_out: int):
        super().__init__()
        self.register_buffer("adjacency", adjacency)  # (K, V, V), row i aggregates the neighbours of joint i
        self.importance = nn.Parameter(torch.ones_like(adjacency))
        self.linear = nn.Linear(adjacency.shape[0] * c_in, c_out)
        self.norm = nn.LayerNorm(c_out)
        self.residual = nn.Linear(c_in, c_out) if c_in != c_out else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        N, V, C = x.shape  # N = batch x frames
        K = self.adjacency.shape[0]
        a = (self.adjacency * self.importance).reshape(K * V, V)
        agg = torch.matmul(a, x)  # (N, K*V, C): all partitions in one MatMul
        agg = agg.reshape(N, K, V, C).transpose(1, 2).reshape(N, V, K * C)  # (N, V, K*C)
        return F.gelu(self.norm(self.linear(agg)) + self.residual(x))


class Block(nn.Module):
    """Pre-norm transformer encoder layer with plain ops (exports to ONNX opset 18 without fused kernels)."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.heads = cfg.heads
        self.ln1 = nn.LayerNorm(cfg.d_model)
        self.qkv = nn.Linear(cfg.d_model, 3 * cfg.d_model)
        self.proj = nn.Linear(cfg.d_model, cfg.d_model)
        self.ln2 = nn.LayerNorm(cfg.d_model)
        self.ffn = nn.Sequential(nn.Linear(cfg.d_model, cfg.ffn), nn.GELU(), nn.Linear(cfg.ffn, cfg.d_model))
        self.drop = nn.Dropout(cfg.dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        B, T, D = x.shape
        h = self.heads
        q, k, v = self.qkv(self.ln1(x)).reshape(B, T, 3, h, D // h).permute(2, 0, 3, 1, 4)  # each (B, h, T, D/h)
        att = torch.softmax(q @ k.transpose(-1, -2) * (D // h) ** -0.5, dim=-1)  # (B, h, T, T): across frames
        y = (att @ v).transpose(1, 2).reshape(B, T, D)  # (B, T, D)
        x = x + self.drop(self.proj(y))
        return x + self.drop(self.ffn(self.ln2(x)))


class GestureNet(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        adjacency = torch.from_numpy(skeleton.hop_partitions(cfg.max_hop)).transpose(1, 2).contiguous()
        widths = (gcn_inputs(cfg),) + tuple(cfg.gcn_channels)
        self.gcn = nn.ModuleList(SpatialGraphConv(adjacency, a, b) for a, b in zip(widths[:-1], widths[1:]))
        self.token = nn.Linear(skeleton.NUM_JOINTS * widths[-1], cfg.d_model)
        # the palm trajectory's way into the token; no bias, so W (palm_t - palm_last) = W palm_t - W palm_last
        self.trajectory = nn.Linear(TRAJ_CHANNELS, cfg.d_model, bias=False) if cfg.streaming else None
        self.pos = nn.Parameter(torch.zeros(1, cfg.window, cfg.d_model))
        self.blocks = nn.ModuleList(Block(cfg) for _ in range(cfg.layers))
        self.ln = nn.LayerNorm(cfg.d_model)
        self.head = nn.Linear(cfg.d_model, cfg.classes)
        nn.init.normal_(self.pos, std=0.02)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, W, 20, 9) window features -> (B, 18) logits."""
        B, T, V, C = x.shape
        if not self.cfg.streaming:
            z = x.reshape(B * T, V, C)
            for layer in self.gcn:
                z = layer(z)  # (B*T, V, C')
            return self.temporal(self.token(z.reshape(B, T, -1)))
        tokens = self.frame_tokens(x.reshape(B * T, V, C)).reshape(B, T, -1)
        return self.window_logits(tokens, x[:, :, 0, TRAJ])  # channels 6-8 are the same for every joint

    def frame_tokens(self, frames: torch.Tensor) -> torch.Tensor:
        """(N, 20, 9) per-frame features -> (N, d) tokens; streaming networks only (they ignore channels 6-8)."""
        z = frames[..., :FRAME_CHANNELS]
        for layer in self.gcn:
            z = layer(z)
        return self.token(z.flatten(1))

    def window_logits(self, tokens: torch.Tensor, palm: torch.Tensor) -> torch.Tensor:
        """(B, W, d) frame tokens and (B, W, 3) palm positions (hand units) of a window -> (B, 18) logits: each
        token gets its palm trajectory relative to the window's last frame, then the encoder runs. Streaming
        networks only; palm already relative to the last frame (a window's channels 6-8) is left as it is."""
        return self.temporal(tokens + self.trajectory(palm - palm[:, -1:]))

    def temporal(self, tokens: torch.Tensor) -> torch.Tensor:
        """(B, W, d) tokens with their trajectory term -> (B, 18) logits: the encoder across time, pooling, head."""
        z = tokens + self.pos
        for block in self.blocks:
            z = block(z)
        return self.head(self.ln(z.mean(dim=1)))  # global average pooling over time


class StreamStep(nn.Module):
    """One stride of the streaming path, as its ONNX graph runs it: the `stride` newest frames' features are
    encoded into tokens, appended to the cached tokens of the frames before them, and the encoder runs over the
    window. Inputs: frames (1, S, 20, 9) per-frame features (channels 6-8 the palm in hand units, not yet made
    relative), cache (1, W, d) the previous W frames' tokens, palm (1, W, 3) every window frame's palm (the S new
    ones last). Outputs: probabilities (1, 18) and tokens (1, S, d), which the caller appends to its cache."""

    def __init__(self, net: GestureNet):
        super().__init__()
        if not net.cfg.streaming:
            raise ValueError("this network computes whole windows only (streaming=False)")
        self.net = net

    def forward(self, frames: torch.Tensor, cache: torch.Tensor, palm: torch.Tensor):
        S = frames.shape[1]
        new = self.net.frame_tokens(frames[0]).unsqueeze(0)  # (1, S, d)
        tokens = torch.cat([cache[:, S:], new], dim=1)  # (1, W, d)
        return torch.softmax(self.net.window_logits(tokens, palm), dim=-1), new


class Probabilities(nn.Module):
    """What ships: the network followed by softmax, so the runtime and the thresholds see probabilities."""

    def __init__(self, net: GestureNet):
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self.net(x), dim=-1)


TRAJ = slice(6, 9)  # the palm-trajectory channels of features.frame_features
TRAJ_CHANNELS = 3
FRAME_CHANNELS = 6  # what a streaming network's graph convolution sees: shape and velocity


def gcn_inputs(cfg: ModelConfig) -> int:
    return FRAME_CHANNELS if cfg.streaming else cfg.in_channels


def count_macs(cfg: ModelConfig, stream_frames: int | None = None) -> int:
    """Multiply-adds of one window (matmuls only; norms and activations are small beside them). With
    `stream_frames` = S: one streaming step, where only S frames go through the graph convolution."""
    V, T, d = skeleton.NUM_JOINTS, cfg.window, cfg.d_model
    F_ = T if stream_frames is None else stream_frames
    K = cfg.max_hop + 1
    widths = (gcn_inputs(cfg),) + tuple(cfg.gcn_channels)
    macs = sum(F_ * (K * V * V * a + V * K * a * b + (V * a * b if a != b else 0))
               for a, b in zip(widths, widths[1:]))
    macs += F_ * V * widths[-1] * d + (T * TRAJ_CHANNELS * d if cfg.streaming else 0)
    per_block = T * d * 3 * d + 2 * T * T * d + T * d * d + 2 * T * d * cfg.ffn
    return macs + cfg.layers * per_block + d * cfg.classes

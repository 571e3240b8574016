"""Train the S-GCN + Transformer on SHREC'21, selecting the epoch by the official event-level metrics on validation.

    python -m export.train --data data/training_set --out runs/fold0 --folds 4 --fold 0
    python -m export.train --data data/training_set --out runs/all --fold -1 --epochs 24   # all 108, fixed epochs
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from edge import features, vocabulary
from edge.decoder import DecoderConfig, decode_windows
from edge.errors import InputError
from export import dataset, evaluate
from export.dataset import IGNORE, AugmentConfig, LabelRule
from export.model import GestureNet, ModelConfig, count_macs

log = logging.getLogger("export.train")
EXTRA_ID_OFFSET = 10_000  # extra sequences' ids in provenance: 10001, 10002, ... never clash with SHREC'21's 1-180


@dataclass
class TrainConfig:
    data: str = "data/training_set"
    val_data: str = ""  # validate on this folder's split instead of `data`'s (then every `data` sequence trains)
    extra_data: str = ""  # more training sequences (e.g. synthetic hands), never used for validation
    out: str = "runs/train"
    folds: int = 4  # validation = sequences with id % folds == fold
    fold: int = 0  # -1: train on every sequence (the shipped model), with a fixed epoch count
    epochs: int = 16  # with cosine decay; three runs of this fit `make train` in under an hour on 2 cores
    eval_every: int = 2  # validation costs ~20 s; every epoch in the last quarter, every `eval_every` before
    batch: int = 32  # as published
    lr: float = 1e-3  # Adam, as published
    weight_decay: float = 1e-4
    train_stride: int = 2  # denser windows than the runtime's stride: more (correlated) samples per epoch
    eval_stride: int = 5  # the published stride, what the runtime runs
    class_cap: int = 700  # windows per gesture class per epoch: long static gestures would otherwise dominate
    no_gesture_windows: int = 4000  # "no gesture" windows per epoch (most of the stream is no gesture)
    hard_negatives: float = 0.0  # share of those drawn from the hand's motion just before and after a gesture
    hard_negative_frames: int = 100  # "just": a window ending within this many frames (2 s) of a gesture
    init: str = ""  # a run folder whose model.pt the network starts from (fine-tuning; same architecture)
    label_smoothing: float = 0.05
    seed: int = 0
    threads: int = 2
    model: ModelConfig = field(default_factory=ModelConfig)
    rule: LabelRule = field(default_factory=LabelRule)
    augment: AugmentConfig = field(default_factory=AugmentConfig)


def epoch_windows(seqs, cfg: TrainConfig, rng: np.random.Generator):
    """Per-frame features of freshly augmented sequences, and the (sequence, end, label) windows to train on."""
    W = cfg.model.window
    feats, picks = [], []
    for i, s in enumerate(seqs):
        pos, ivs = dataset.augment(s, rng, cfg.augment)
        feats.append(features.frame_features(pos))
        ends = features.window_ends(len(pos), W, cfg.train_stride)
        labels = dataset.window_labels(ivs, len(pos), ends, W, cfg.rule)
        picks.append(np.stack([np.full(len(ends), i), ends, labels, near_gesture(ivs, ends, cfg.hard_negative_frames)],
                              axis=1))
    allw = np.concatenate(picks)
    chosen = []
    for c in range(len(vocabulary.CLASSES)):
        idx = np.flatnonzero(allw[:, 2] == c)
        if c != vocabulary.NO_GESTURE_INDEX:
            chosen.append(rng.choice(idx, size=min(cfg.class_cap, len(idx)), replace=False))
            continue
        # the hard ones (a hand forming or leaving a shape around a gesture) first, up to their share
        near = idx[allw[idx, 3] == 1]
        hard = rng.choice(near, size=min(round(cfg.hard_negatives * cfg.no_gesture_windows), len(near)), replace=False)
        rest = np.setdiff1d(idx, hard)
        chosen += [hard, rng.choice(rest, size=min(cfg.no_gesture_windows - len(hard), len(rest)), replace=False)]
    chosen = np.concatenate(chosen)
    rng.shuffle(chosen)
    return feats, allw[chosen][:, :3]


def near_gesture(intervals, ends: np.ndarray, frames: int) -> np.ndarray:
    """1 for windows (by 1-based end frame) ending within `frames` before a gesture's start or after its end."""
    near = np.zeros(len(ends), dtype=np.int64)
    for iv in intervals:
        near |= (ends >= iv.start - frames) & (ends <= iv.end + frames)
    return near


def gather(feats, rows: np.ndarray, window: int) -> torch.Tensor:
    """(B, W, 20, 9) model input for windows (sequence index, 1-based end frame)."""
    batch = np.stack([feats[s][e - window : e] for s, e in rows[:, :2]])
    return torch.from_numpy(features.window_features(batch))


@torch.no_grad()
def window_probs(net: GestureNet, frames: np.ndarray, stride: int, batch: int = 512) -> tuple[np.ndarray, np.ndarray]:
    """Probabilities of every window of one sequence at `stride`, and the windows' end frames."""
    net.eval()
    W = net.cfg.window
    ff = features.frame_features(frames)
    ends = features.window_ends(len(frames), W, stride)
    out = []
    if net.cfg.streaming:  # each frame's token once, as the stream models compute it (the same numbers)
        tokens = net.frame_tokens(torch.from_numpy(ff))  # (T, d)
        palm = torch.from_numpy(ff[:, 0, 6:9])  # (T, 3)
        for k in range(0, len(ends), batch):
            idx = torch.from_numpy(ends[k : k + batch, None] - W + np.arange(W)[None])  # (B, W) 0-based frames
            out.append(torch.softmax(net.window_logits(tokens[idx], palm[idx]), dim=-1).numpy())
        return np.concatenate(out), ends
    for k in range(0, len(ends), batch):
        e = ends[k : k + batch]
        x = features.windows_at(ff, e, W)
        out.append(torch.softmax(net(torch.from_numpy(x)), dim=-1).numpy())
    return np.concatenate(out), ends


def train(cfg: TrainConfig) -> dict:
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    rng = np.random.default_rng(cfg.seed)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    seqs = dataset.load(cfg.data)
    ids = [s.id for s in seqs]
    if cfg.val_data:  # e.g. train on synthetic streams, validate on the real split
        train_ids = ids
        real = dataset.load(cfg.val_data)
        _, val_ids = dataset.split([s.id for s in real], cfg.folds, cfg.fold)
        train_seqs, val_seqs = seqs, [s for s in real if s.id in set(val_ids)]
    else:
        train_ids, val_ids = dataset.split(ids, cfg.folds, cfg.fold) if cfg.fold >= 0 else (ids, [])
        train_seqs = [s for s in seqs if s.id in set(train_ids)]
        val_seqs = [s for s in seqs if s.id in set(val_ids)]
    if cfg.extra_data:
        extra = [dataset.Sequence(EXTRA_ID_OFFSET + s.id, s.frames, s.intervals) for s in dataset.load(cfg.extra_data)]
        train_seqs = train_seqs + extra
        train_ids = list(train_ids) + [s.id for s in extra]
    net = GestureNet(cfg.model)
    if cfg.init:
        _start_from(net, Path(cfg.init))
    params = sum(p.numel() for p in net.parameters())
    log.info("model: %d parameters, %.1f M multiply-adds per window", params, count_macs(cfg.model) / 1e6)
    log.info("train %d sequences, validation %d: %s", len(train_seqs), len(val_seqs), val_ids)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    # cosine decay per epoch: the published Adam at 1e-3, annealed so the last epochs settle
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda e: 0.5 * (1 + np.cos(np.pi * e / cfg.epochs)))
    history, best = [], None
    for epoch in range(1, cfg.epochs + 1):
        t0 = time.time()
        feats, rows = epoch_windows(train_seqs, cfg, rng)
        loss = _train_epoch(net, opt, feats, rows, cfg, epoch)
        sched.step()
        rec = {"epoch": epoch, "loss": loss, "windows": len(rows), "seconds": round(time.time() - t0, 1)}
        due = epoch % cfg.eval_every == 0 or epoch > cfg.epochs * 3 // 4
        if val_seqs and due:
            rec |= evaluate_validation(net, val_seqs, cfg)
            if best is None or rec["select"] > best["select"]:
                best = rec
                torch.save(net.state_dict(), out / "model.pt")
        elif not val_seqs:
            torch.save(net.state_dict(), out / "model.pt")
        history.append(rec)
        log.info("epoch %s", json.dumps(rec))
        (out / "history.json").write_text(json.dumps(history, indent=1))
    summary = {"config": _jsonable(cfg), "params": params, "macs": count_macs(cfg.model), "history": history,
               "best": best, "train_ids": train_ids, "val_ids": val_ids}
    (out / "train.json").write_text(json.dumps(summary, indent=1))
    return summary


def _start_from(net: GestureNet, run: Path) -> None:
    path = run / "model.pt"
    try:
        state = torch.load(path, map_location="cpu")
    except (OSError, RuntimeError) as e:
        raise InputError(path, f"cannot read the --init checkpoint: {e}", field="init") from None
    try:
        net.load_state_dict(state)
    except RuntimeError as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise InputError(path, f"not this architecture's checkpoint ({first})", field="init") from None
    log.info("starting from %s", path)


def _train_epoch(net, opt, feats, rows, cfg: TrainConfig, epoch: int) -> float:
    net.train()
    total, n = 0.0, 0
    bar = tqdm(range(0, len(rows), cfg.batch), desc=f"epoch {epoch}/{cfg.epochs}", leave=False, mininterval=2)
    for k in bar:
        b = rows[k : k + cfg.batch]
        x, y = gather(feats, b, cfg.model.window), torch.from_numpy(b[:, 2])
        loss = F.cross_entropy(net(x), y, ignore_index=IGNORE, label_smoothing=cfg.label_smoothing)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        opt.step()
        total, n = total + loss.item() * len(b), n + len(b)
        bar.set_postfix(loss=f"{total / n:.3f}")
    return round(total / max(n, 1), 4)


def evaluate_validation(net, val_seqs, cfg: TrainConfig) -> dict:
    """Event-level metrics on validation with the published thresholds alpha(C) and the default decoder."""
    W = cfg.model.window
    probs = {s.id: window_probs(net, s.frames, cfg.eval_stride) for s in val_seqs}
    labels = {s.id: dataset.window_labels(s.intervals, len(s.frames), probs[s.id][1], W, cfg.rule) for s in val_seqs}
    alpha = evaluate.alpha_thresholds(probs, labels)
    truth = {s.id: s.intervals for s in val_seqs}
    decoded = {sid: decode_windows(p, e, alpha, W, DecoderConfig()) for sid, (p, e) in probs.items()}
    rep = evaluate.score_decoded(decoded, truth)
    acc = np.mean(np.concatenate([(p.argmax(1) == labels[sid])[labels[sid] != IGNORE]
                                  for sid, (p, _) in probs.items()]))
    s = rep.summary()
    return {"window_acc": round(float(acc), 4), "det": round(s["detection_rate"], 4),
            "fp": round(s["false_positive_rate"], 4), "jaccard": round(s["jaccard"], 4),
            "select": round(s["jaccard"], 4)}


def _jsonable(cfg) -> dict:
    return json.loads(json.dumps(asdict(cfg), default=list))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    for f, default in asdict(TrainConfig()).items():
        if not isinstance(default, dict):
            ap.add_argument(f"--{f.replace('_', '-')}", type=type(default), default=default)
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s", datefmt="%H:%M:%S")
    train(TrainConfig(**vars(args)))


if __name__ == "__main__":
    main()

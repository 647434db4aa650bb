"""``python -m core.train``: contrastive training of the descriptor field (paper §3.2.1, Eq. 2).

Each step draws scene triplets (S, S+, S-) from the training rooms
(``triplets.py``): query points q in S, their counterparts q+ in S+ and the
same locations in S-. The InfoNCE loss with temperature tau (Eq. 2)
    L = -log exp(D(q;S).D(q+;S+)/tau) / sum_{S~ in {S+, S-}} exp(D(q;S).D(q+;S~)/tau)
pulls the field to agree on positive pairs and disagree on the perturbed
negatives; ``--context-negatives`` adds the context triplets of ``triplets.py``,
``--hard-negatives`` its hard ones (rearranged or mirrored) and ``--init``
fine-tunes a field from its weight file. Adam (lr 1e-4), a fixed seed,
checkpoints with resume, validation on held-out rooms, and export of the
weights to the plain array format of ``field.py``. Multi-process training through torch.distributed (DDP, gloo on
CPU): ``torchrun --nproc_per_node 2 -m core.train ...``. Imports torch.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch import nn

from .. import folders
from ..data.datasets import SplitSizes, default_cache_dir, load_rooms
from ..data.shapes import ShapeLibrary
from ..errors import BadInput
from ..field.descriptor import (
    FieldConfig,
    Neighbourhoods,
    gather_neighbourhoods,
    load_field,
    save_field,
)
from ..preset import load_preset
from ..scene.keypoints import build_keypoint_scene
from ..scene.labels import NUM_CLASSES
from ..scene.scene import Scene
from .field_torch import (
    TorchDescriptorField,
    export_weights,
    initialise_from,
    neighbourhood_tensors,
)
from .triplets import Triplet, make_triplet


@dataclass(frozen=True)
class TrainConfig:
    """Everything that defines a training run (recorded in checkpoints and the model card)."""

    iterations: int = 20000
    batch_triplets: int = 4           # paper: 4 triplets
    queries_per_triplet: int = 32     # paper: 32 queries
    lr: float = 1e-4
    lr_drop_at: float = 0.4           # lr x 0.2 at 40 % (reference code)
    tau: float = 0.2
    scene_negatives: float = 0.3      # metres; 0 = the paper's single S- negative only
    context_negatives: float = 0.0    # share of context triplets (triplets.py); 0 = the paper's only
    positive_translation: float = 0.0  # metres of pose noise on S+ objects (triplets.py); 0 = paper
    positive_yaw: float = 0.0         # degrees of yaw noise on S+ objects; 0 = paper
    hard_negatives: float = 0.0       # share of hard triplets (rearranged or mirrored, triplets.py)
    init: str = ""                    # field file the run starts from (fine-tuning); "" = seeded init
    dropout: float = 0.0             # reference code 0.1; off: abundant synthetic data, and 30 % faster on CPU
    seed: int = 0
    validate_every: int = 500
    checkpoint_every: int = 500
    val_triplets: int = 64


@dataclass(frozen=True)
class Batch:
    """Gathered neighbourhoods of a batch: anchor, positive and negative queries.

    ``group`` (triplet of each query) and ``where`` (the query's place in S+) say
    which other positives may serve as in-scene negatives.
    """

    anchor: tuple[torch.Tensor, ...]
    positive: tuple[torch.Tensor, ...]
    negative: tuple[torch.Tensor, ...]
    group: torch.Tensor
    where: torch.Tensor


def _gather(scene: Scene, queries: np.ndarray, cfg: FieldConfig) -> Neighbourhoods:
    """The field's input at the queries. Only the context keypoints matter, and an FPS
    prefix is itself an FPS, so sampling straight to the context budget is exact."""
    kp, _ = build_keypoint_scene(scene, cfg.context_points)
    return gather_neighbourhoods(kp, queries, cfg.radius, cfg.max_tokens)


def _stack(nbs: list, device: str) -> tuple[torch.Tensor, ...]:
    k = max(nb.distance.shape[1] for nb in nbs)

    def pad(a: np.ndarray, value) -> np.ndarray:
        return np.pad(a, ((0, 0), (0, k - a.shape[1])) + ((0, 0),) * (a.ndim - 2),
                      constant_values=value)

    merged = Neighbourhoods(np.concatenate([pad(nb.distance, 0.0) for nb in nbs]),
                            np.concatenate([pad(nb.classes, 0) for nb in nbs]),
                            np.concatenate([pad(nb.mask, False) for nb in nbs]),
                            np.concatenate([pad(nb.offsets, 0.0) for nb in nbs]))
    return neighbourhood_tensors(merged.rows(np.arange(len(merged.mask))), device)


def make_batch(triplets: list[Triplet], cfg: FieldConfig, queries: int,
               rng: np.random.Generator, device: str = "cpu") -> Batch:
    """Neighbourhoods of ``queries`` sampled query pairs per triplet."""
    a, p, n, group, where = [], [], [], [], []
    for k, t in enumerate(triplets):
        pick = rng.choice(len(t.queries), size=min(queries, len(t.queries)), replace=False)
        a.append(_gather(t.anchor, t.queries[pick], cfg))
        p.append(_gather(t.positive, t.queries_pos[pick], cfg))
        n.append(_gather(t.negative, t.queries_pos[pick], cfg))
        group.append(np.full(len(pick), k))
        where.append(t.queries_pos[pick])
    return Batch(_stack(a, device), _stack(p, device), _stack(n, device),
                 torch.from_numpy(np.concatenate(group)).to(device),
                 torch.from_numpy(np.concatenate(where)).float().to(device))


def info_nce(model: nn.Module, batch: Batch, tau: float, scene_negatives: float = 0.0
             ) -> tuple[torch.Tensor, torch.Tensor]:
    """Eq. 2 with S~ in {S+, S-}; returns the loss and the contrastive accuracy (pos vs S-).

    With ``scene_negatives`` > 0 the other positives of the same triplet lying
    farther than that many metres from the query's place also enter the
    denominator: they teach the field *where* in a matching scene a point is,
    not only whether the scene matches.
    """
    fa = model(*batch.anchor)
    fp = model(*batch.positive)
    fn = model(*batch.negative)
    pos = (fa * fp).sum(-1, keepdim=True)
    neg = (fa * fn).sum(-1, keepdim=True)
    columns = [pos, neg]
    if scene_negatives > 0:
        sims = fa @ fp.T
        far = torch.cdist(batch.where, batch.where) > scene_negatives
        allowed = (batch.group[:, None] == batch.group[None, :]) & far
        columns.append(sims.masked_fill(~allowed, float("-inf")))
    logits = torch.cat(columns, dim=1) / tau
    loss = nn.functional.cross_entropy(logits, torch.zeros(len(logits), dtype=torch.long,
                                                           device=logits.device))
    accuracy = (pos[:, 0] > neg[:, 0]).float().mean()
    return loss, accuracy


def _triplets(rooms: list[Scene], shapes: ShapeLibrary, count: int, rng: np.random.Generator,
              cfg: TrainConfig | None = None) -> list[Triplet]:
    """``count`` triplets; without ``cfg`` the paper's (validation), else with its options."""
    options = {} if cfg is None else dict(context_share=cfg.context_negatives,
                                          positive_translation=cfg.positive_translation,
                                          positive_yaw=np.radians(cfg.positive_yaw),
                                          hard_share=cfg.hard_negatives)
    return [make_triplet(rooms[int(rng.integers(len(rooms)))], shapes, rng, **options)
            for _ in range(count)]


def validate(model: nn.Module, val: list[Batch], tau: float) -> dict[str, float]:
    model.eval()
    with torch.no_grad():
        stats = [info_nce(model, b, tau) for b in val]  # the paper's loss: comparable across runs
    model.train()
    return {"val_loss": float(np.mean([s[0].item() for s in stats])),
            "val_accuracy": float(np.mean([s[1].item() for s in stats]))}


def _progress(step: int, total: int, loss: float, acc: float, started: float, extra: str = "") -> None:
    done = step / total
    bar = "#" * int(30 * done) + "-" * (30 - int(30 * done))
    rate = step / max(time.time() - started, 1e-9)
    eta = (total - step) / max(rate, 1e-9)
    sys.stderr.write(f"\r[{bar}] {step}/{total} loss {loss:.4f} acc {acc:.3f} "
                     f"{rate:.1f} it/s eta {eta / 60:.1f} min {extra}")
    sys.stderr.flush()


def train(net: FieldConfig, cfg: TrainConfig, out_dir: Path, cache_dir: Path | None,
          device: str = "cpu", resume: bool = True, log=print, sizes: SplitSizes | None = None) -> dict:
    """Train (or resume) and write checkpoints, the exported weights and a metrics log."""
    distributed = dist.is_available() and "WORLD_SIZE" in os.environ and int(os.environ["WORLD_SIZE"]) > 1
    rank = 0
    if distributed:
        dist.init_process_group("gloo" if device == "cpu" else "nccl")
        rank = dist.get_rank()
        if device == "cuda":                      # one GPU per process
            device = f"cuda:{os.environ.get('LOCAL_RANK', '0')}"
            torch.cuda.set_device(device)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng([cfg.seed, rank])
    cache_dir = cache_dir or default_cache_dir()
    shapes = ShapeLibrary.load(cache_dir)            # primitives where the cache has no catalogs
    train_rooms = load_rooms("train", cache_dir, sizes=sizes)
    val_rooms = load_rooms("val", cache_dir, sizes=sizes)
    model = TorchDescriptorField(net, dropout=cfg.dropout)
    if cfg.init:
        initialise_from(model, load_field(cfg.init))
    model = model.to(device)
    core_model: nn.Module = model
    if distributed:
        model = nn.parallel.DistributedDataParallel(model)
    opt = torch.optim.Adam(core_model.parameters(), lr=cfg.lr)
    out_dir.mkdir(parents=True, exist_ok=True)
    ckpt = out_dir / "checkpoint.pt"
    history: list[dict] = []
    start_step = 0
    if resume and ckpt.exists():
        state = torch.load(ckpt, map_location=device, weights_only=True)
        core_model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        start_step = int(state["step"])
        history = json.loads((out_dir / "history.json").read_text()) if (out_dir / "history.json").exists() else []
        rng = np.random.default_rng([cfg.seed, rank, start_step])
        log(f"resumed from step {start_step}")
    val_rng = np.random.default_rng(cfg.seed + 12345)
    val_batches = [make_batch(_triplets(val_rooms, shapes, cfg.batch_triplets, val_rng), net,
                              cfg.queries_per_triplet, val_rng, device)
                   for _ in range(max(1, cfg.val_triplets // cfg.batch_triplets))]
    started = time.time()
    elapsed_before = history[-1]["wall_s"] if history else 0.0
    loss_ema, acc_ema = None, None
    for step in range(start_step, cfg.iterations):
        lr = cfg.lr * (0.2 if step >= cfg.lr_drop_at * cfg.iterations else 1.0)
        for group in opt.param_groups:
            group["lr"] = lr
        batch = make_batch(_triplets(train_rooms, shapes, cfg.batch_triplets, rng, cfg), net,
                           cfg.queries_per_triplet, rng, device)
        loss, acc = info_nce(model, batch, cfg.tau, cfg.scene_negatives)
        opt.zero_grad()
        loss.backward()
        opt.step()
        loss_ema = loss.item() if loss_ema is None else 0.98 * loss_ema + 0.02 * loss.item()
        acc_ema = acc.item() if acc_ema is None else 0.98 * acc_ema + 0.02 * acc.item()
        done = step + 1
        if rank == 0:
            _progress(done - start_step, cfg.iterations - start_step, loss_ema, acc_ema, started)
        if rank == 0 and (done % cfg.checkpoint_every == 0 or done == cfg.iterations):
            record = {"step": done, "loss": loss_ema, "accuracy": acc_ema, "lr": lr,
                      "wall_s": elapsed_before + time.time() - started}
            if done % cfg.validate_every == 0 or done == cfg.iterations:
                record.update(validate(core_model, val_batches, cfg.tau))
            history.append(record)
            tmp = out_dir / "checkpoint.tmp.pt"
            torch.save({"model": core_model.state_dict(), "optimizer": opt.state_dict(),
                        "step": done, "net": dataclasses.asdict(net),
                        "train": dataclasses.asdict(cfg)}, tmp)
            os.replace(tmp, ckpt)
            (out_dir / "history.json").write_text(json.dumps(history, indent=1))
            export(core_model, out_dir / "field.npz", cfg, history)
            sys.stderr.write("\n")
            log(json.dumps(record))
    if distributed:
        dist.barrier()
        dist.destroy_process_group()
    return history[-1] if history else {}


def export(model: TorchDescriptorField, path: Path, cfg: TrainConfig, history: list[dict]) -> None:
    last = history[-1] if history else {}
    meta = {"trained": True, "train_config": dataclasses.asdict(cfg), "step": last.get("step"),
            "wall_s": last.get("wall_s"), "val_accuracy": last.get("val_accuracy"),
            "val_loss": last.get("val_loss")}
    save_field(export_weights(model, meta), path)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m core.train", description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(folders.CACHE / "train"), help="checkpoint folder")
    parser.add_argument("--cache", default=str(folders.CACHE), help="prepared data (python -m core.data)")
    parser.add_argument("--iterations", type=int, default=TrainConfig.iterations)
    parser.add_argument("--batch-triplets", type=int, default=TrainConfig.batch_triplets)
    parser.add_argument("--queries", type=int, default=TrainConfig.queries_per_triplet)
    parser.add_argument("--lr", type=float, default=TrainConfig.lr)
    parser.add_argument("--scene-negatives", type=float, default=TrainConfig.scene_negatives,
                        help="metres; other queries of the triplet farther than this are negatives too (0: off)")
    parser.add_argument("--context-negatives", type=float, default=TrainConfig.context_negatives,
                        help="share of triplets whose negative keeps the queried object and changes "
                             "its surroundings (0: the paper's negatives only)")
    parser.add_argument("--positive-translation", type=float,
                        default=TrainConfig.positive_translation,
                        help="metres of planar pose noise on every S+ object (0: the paper's S+)")
    parser.add_argument("--positive-yaw", type=float, default=TrainConfig.positive_yaw,
                        help="degrees of yaw noise on every S+ object (0: the paper's S+)")
    parser.add_argument("--hard-negatives", type=float, default=TrainConfig.hard_negatives,
                        help="share of triplets whose negative is hard: slightly rearranged or the "
                             "mirror image about the queried object (0: off)")
    parser.add_argument("--init", default="",
                        help="start from this field .npz (fine-tuning) instead of a seeded network; "
                             "--network may then only add to it (e.g. {\"pair_hidden\": 16})")
    parser.add_argument("--seed", type=int, default=TrainConfig.seed)
    parser.add_argument("--validate-every", type=int, default=TrainConfig.validate_every)
    parser.add_argument("--checkpoint-every", type=int, default=TrainConfig.checkpoint_every)
    parser.add_argument("--val-triplets", type=int, default=TrainConfig.val_triplets)
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    parser.add_argument("--no-resume", action="store_true")
    parser.add_argument("--network", default=None,
                        help="JSON of FieldConfig overrides (default: the untrained preset's size)")
    parser.add_argument("--export", default=None, help="also copy the final weights to this .npz")
    parser.add_argument("--rooms", default=None,
                        help="procedural rooms per split as TRAIN,VAL,TEST (default: the prepared splits)")
    parser.add_argument("--threads", type=int, default=None,
                        help="torch threads (1 is fastest when other jobs share the cores)")
    args = parser.parse_args(argv)
    for flag, value in (("--positive-translation", args.positive_translation),
                        ("--positive-yaw", args.positive_yaw),
                        ("--context-negatives", args.context_negatives),
                        ("--hard-negatives", args.hard_negatives)):
        if value < 0:
            parser.error(f"{flag} must not be negative, got {value}")
    if args.device == "cuda" and not torch.cuda.is_available():
        parser.error("--device cuda: no CUDA device is available")
    if args.threads:
        torch.set_num_threads(args.threads)
    init = None
    if args.init:
        try:
            init = load_field(args.init)
        except BadInput as exc:
            parser.error(f"--init: {exc}")
    base = (init or load_field(load_preset("untrained").field_path)).config
    net = dataclasses.replace(base, num_classes=NUM_CLASSES, **json.loads(args.network or "{}"))
    cfg = TrainConfig(iterations=args.iterations, batch_triplets=args.batch_triplets,
                      queries_per_triplet=args.queries, lr=args.lr, seed=args.seed,
                      scene_negatives=args.scene_negatives,
                      context_negatives=args.context_negatives, init=args.init,
                      positive_translation=args.positive_translation,
                      positive_yaw=args.positive_yaw, hard_negatives=args.hard_negatives,
                      validate_every=args.validate_every, checkpoint_every=args.checkpoint_every,
                      val_triplets=args.val_triplets)
    sizes = None
    if args.rooms:
        try:
            sizes = SplitSizes(*(int(v) for v in args.rooms.split(",")))
        except (TypeError, ValueError):
            parser.error("--rooms takes three counts: TRAIN,VAL,TEST")
    if init is not None:                      # the network must take the file's weights
        try:
            initialise_from(TorchDescriptorField(net), init)
        except ValueError as exc:
            parser.error(f"--init: {exc}")
    final = train(net, cfg, Path(args.out), Path(args.cache), args.device,
                  resume=not args.no_resume, sizes=sizes)
    if args.export and (not dist.is_initialized()) and os.environ.get("RANK", "0") == "0":
        Path(args.export).write_bytes((Path(args.out) / "field.npz").read_bytes())
    print(json.dumps(final))

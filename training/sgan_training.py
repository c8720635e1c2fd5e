"""Training loop for the Social GAN predictor (Gupta et al., CVPR 2018).

Each batch does one discriminator step and one generator step, as in the paper:

- discriminator: binary cross-entropy, real windows against generated ones;
- generator: adversarial loss (``adv_weight``) plus the paper's *variety loss*:
  draw ``variety_k`` futures per human and penalise only the best of them,
  ``min_k mean_t ||y_t - y_hat_t^(k)||``, which makes the samples spread over
  the plausible futures instead of collapsing onto their mean (SGAN-20V-20
  uses k = 20).

Training is seeded (numpy and torch), runs on one CPU thread by default and
shows a tqdm progress bar. Data are augmented by random rotations of whole
windows; learning rates follow a cosine schedule over the run.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from planner.prediction.sgan_model import Discriminator, Generator, SganConfig
from training.trajectories import iter_batches


@dataclass(frozen=True)
class TrainConfig:
    """Hyper-parameters of one training run.

    Attributes:
        epochs: passes over the training windows.
        seed: seed for numpy and torch.
        variety_k: samples per human in the variety loss.
        adv_weight: weight of the adversarial term in the generator loss.
        lr: Adam learning rate (generator and discriminator).
        max_humans: padded humans per batch (batch size in humans).
        clip_norm: gradient-norm clip for both networks.
        rotate: random-rotation augmentation.
        model: network sizes.
    """

    epochs: int = 30
    seed: int = 0
    variety_k: int = 20
    adv_weight: float = 0.05
    lr: float = 1e-3
    max_humans: int = 384
    clip_norm: float = 1.5
    rotate: bool = True
    model: SganConfig = field(default_factory=SganConfig)

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.variety_k < 1 or self.max_humans < 1:
            raise ValueError("epochs, variety_k and max_humans must be >= 1")


@dataclass
class TrainReport:
    """What a run did: final losses and wall time."""

    epochs: int
    steps: int
    windows: int
    humans: int
    wall_s: float
    final_variety_m: float
    final_d_loss: float
    config: dict[str, object]


def variety_loss(pred: torch.Tensor, truth: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Best-of-k average displacement error [m].

    Args:
        pred: ``(B, N, K, T, 2)`` [m] sampled futures.
        truth: ``(B, N, T, 2)`` [m] true futures.
        mask: ``(B, N)`` True where a human exists.

    Returns:
        scalar: mean over humans of ``min_k mean_t ||pred - truth||``.
    """
    err = torch.sqrt(((pred - truth[:, :, None]) ** 2).sum(-1) + 1e-9).mean(-1)  # (B, N, K)
    best = err.min(dim=-1).values
    m = mask.to(best.dtype)
    return (best * m).sum() / m.sum().clamp(min=1.0)


def train_sgan(
    windows: Sequence[np.ndarray],
    cfg: TrainConfig,
    device: str = "cpu",
    progress: bool = True,
) -> tuple[Generator, TrainReport]:
    """Train a generator (and its discriminator) on ``obs_len + pred_len`` windows.

    Args:
        windows: ``(N, obs_len + pred_len, 2)`` [m] arrays (see
            :func:`training.trajectories.windows_of`).
        cfg: hyper-parameters.
        device: torch device.
        progress: show a tqdm bar.

    Returns:
        the trained generator (eval mode, on the CPU) and a report.

    Raises:
        ValueError: no windows, or windows of the wrong length.
    """
    mcfg = cfg.model
    length = mcfg.obs_len + mcfg.pred_len
    if not windows:
        raise ValueError("no training windows (tracks shorter than obs_len + pred_len?)")
    if any(w.ndim != 3 or w.shape[1] != length for w in windows):
        raise ValueError(f"every window must be (N, {length}, 2)")
    rng = np.random.default_rng(cfg.seed)
    torch.manual_seed(cfg.seed)
    gen, disc = Generator(mcfg).to(device), Discriminator(mcfg).to(device)
    opt_g = torch.optim.Adam(gen.parameters(), lr=cfg.lr)
    opt_d = torch.optim.Adam(disc.parameters(), lr=cfg.lr)
    n_batches = sum(1 for _ in iter_batches(windows, cfg.max_humans, np.random.default_rng(0), False))
    total = n_batches * cfg.epochs
    sched_g = torch.optim.lr_scheduler.CosineAnnealingLR(opt_g, T_max=total)
    sched_d = torch.optim.lr_scheduler.CosineAnnealingLR(opt_d, T_max=total)
    bce = nn.BCEWithLogitsLoss()
    start = time.perf_counter()
    steps, var_avg, d_avg = 0, float("nan"), float("nan")
    bar = tqdm(total=total, desc="train sgan", unit="batch", disable=not progress)
    for _epoch in range(cfg.epochs):
        for traj_np, mask_np in iter_batches(windows, cfg.max_humans, rng, cfg.rotate):
            traj = torch.as_tensor(traj_np, device=device)
            mask = torch.as_tensor(mask_np, device=device)
            obs, fut = traj[:, :, : mcfg.obs_len], traj[:, :, mcfg.obs_len :]
            pred = gen(obs, mask, cfg.variety_k)
            real = traj[mask]
            fake = torch.cat([obs, pred[:, :, 0]], dim=2)[mask]

            logit_real, logit_fake = disc(real), disc(fake.detach())
            d_loss = bce(logit_real, torch.ones_like(logit_real)) + bce(
                logit_fake, torch.zeros_like(logit_fake)
            )
            opt_d.zero_grad()
            d_loss.backward()
            nn.utils.clip_grad_norm_(disc.parameters(), cfg.clip_norm)
            opt_d.step()

            var = variety_loss(pred, fut, mask)
            adv_logit = disc(fake)
            g_loss = var + cfg.adv_weight * bce(adv_logit, torch.ones_like(adv_logit))
            opt_g.zero_grad()
            g_loss.backward()
            nn.utils.clip_grad_norm_(gen.parameters(), cfg.clip_norm)
            opt_g.step()
            sched_g.step()
            sched_d.step()

            steps += 1
            v, d = float(var.detach()), float(d_loss.detach())
            var_avg = v if steps == 1 else 0.98 * var_avg + 0.02 * v
            d_avg = d if steps == 1 else 0.98 * d_avg + 0.02 * d
            bar.update(1)
            bar.set_postfix(variety_m=f"{var_avg:.3f}", d_loss=f"{d_avg:.3f}")
    bar.close()
    gen = gen.cpu().eval()
    report = TrainReport(
        epochs=cfg.epochs,
        steps=steps,
        windows=len(windows),
        humans=int(sum(w.shape[0] for w in windows)),
        wall_s=time.perf_counter() - start,
        final_variety_m=var_avg,
        final_d_loss=d_avg,
        config={**{k: v for k, v in asdict(cfg).items() if k != "model"}, "model": mcfg.to_dict()},
    )
    return gen, report

"""Training of the residual mixture predictor (:mod:`planner.prediction.resmix`).

The network is fitted by maximum likelihood: the loss is the negative log
density of the true 12-step residual (future minus constant velocity, in the
walker's frame) under the predicted mixture of low-rank Gaussians (a mixture
density network, Bishop 1994; the Gaussian-mixture output of Trajectron++,
Salzmann et al., ECCV 2020). Likelihood, not best-of-k, is what makes the
spread match the errors (the KDE NLL measures exactly that), while the
mixture's modes keep best-of-20 low.

- **Normalised coordinates.** Inputs and targets are in each walker's frame
  (origin at the last observed position, x-axis along the last displacement),
  so rotation and translation augmentation are identities for this model.
- **Flip augmentation.** Each example is mirrored across the walker's x-axis
  with probability 1/2 (pedestrians keep left as often as right across the
  ETH/UCY scenes; the simulator's keep-right rule is not in the data).
- **Validation and early stopping.** The last ``val_fraction`` of every
  training file's windows (in time, after a gap of one window length so no
  step is shared) is the validation split; training stops when its NLL has
  not improved for ``patience`` epochs and the best epoch's weights are kept;
  the learning rate halves after ``patience // 3`` epochs without improvement.

Seeded (numpy and torch), one CPU thread, a tqdm bar per run.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical, LowRankMultivariateNormal, MixtureSameFamily
from tqdm import tqdm

from planner.prediction.resmix import (
    ResmixConfig,
    cv_local,
    decode_head,
    features,
    flip_signs,
    time_bases,
    walker_frames,
)


@dataclass(frozen=True)
class ResmixTrainConfig:
    """Hyper-parameters of one training run.

    Attributes:
        max_epochs: upper bound on passes over the training examples.
        patience: epochs without a better validation NLL before stopping.
        seed: seed for numpy and torch.
        lr: Adam learning rate.
        weight_decay: Adam (L2) weight decay.
        batch_size: examples (walkers) per step.
        val_fraction: share of each file's windows, at its end, used for validation.
        flip: mirror augmentation.
        model: network sizes.
    """

    max_epochs: int = 80
    patience: int = 6
    seed: int = 0
    lr: float = 2e-3
    weight_decay: float = 1e-5
    batch_size: int = 256
    val_fraction: float = 0.15
    flip: bool = True
    model: ResmixConfig = field(default_factory=ResmixConfig)

    def __post_init__(self) -> None:
        if self.max_epochs < 1 or self.patience < 1 or self.batch_size < 1:
            raise ValueError("max_epochs, patience and batch_size must be >= 1")
        if not 0.0 < self.val_fraction < 1.0:
            raise ValueError("val_fraction must be in (0, 1)")


@dataclass
class ResmixTrainReport:
    """What a run did."""

    epochs: int
    best_epoch: int
    train_examples: int
    val_examples: int
    best_val_nll: float
    final_train_nll: float
    wall_s: float
    config: dict[str, object]


class ResmixNet(nn.Module):
    """The torch twin of :class:`planner.prediction.resmix.ResmixPredictor`'s MLP."""

    def __init__(self, cfg: ResmixConfig) -> None:
        super().__init__()
        self.cfg = cfg
        dims = [cfg.feature_dim] + [cfg.hidden] * cfg.layers + [cfg.output_dim]
        mods: list[nn.Module] = []
        for i in range(len(dims) - 1):
            mods.append(nn.Linear(dims[i], dims[i + 1]))
            if i < len(dims) - 2:
                mods.append(nn.ReLU())
        self.mlp = nn.Sequential(*mods)
        mean_basis, var_basis = time_bases(cfg)
        self.register_buffer("mean_basis", torch.as_tensor(mean_basis, dtype=torch.float32))
        self.register_buffer("var_basis", torch.as_tensor(var_basis, dtype=torch.float32))

    def distribution(self, feats: torch.Tensor) -> MixtureSameFamily:
        """The mixture over the flattened ``(T * 2)`` residual of each row of ``feats``."""
        cfg = self.cfg
        logits, loc, factor, diag = decode_head(
            self.mlp(feats), cfg, self.mean_basis, self.var_basis, nn.functional.softplus
        )
        b, m = logits.shape
        d = 2 * cfg.pred_len
        comp = LowRankMultivariateNormal(
            loc.reshape(b, m, d), factor.reshape(b, m, cfg.rank, d).transpose(-1, -2), diag.reshape(b, m, d)
        )
        return MixtureSameFamily(Categorical(logits=logits), comp)

    def layer_arrays(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """``[(W, b), ...]`` as numpy arrays, the layout the predictor loads."""
        return [
            (m.weight.detach().cpu().numpy().copy(), m.bias.detach().cpu().numpy().copy())
            for m in self.mlp
            if isinstance(m, nn.Linear)
        ]


def examples_of(windows: Sequence[np.ndarray], cfg: ResmixConfig) -> tuple[np.ndarray, np.ndarray]:
    """Features and residual targets of every walker of every window.

    Args:
        windows: ``(N, obs_len + pred_len, 2)`` [m] arrays.
        cfg: network sizes.

    Returns:
        ``(E, F)`` features and ``(E, T * 2)`` [m] residuals (future minus
        constant velocity, walker frame), float32.
    """
    feats, targets = [], []
    for w in windows:
        obs, fut = w[:, : cfg.obs_len], w[:, cfg.obs_len : cfg.obs_len + cfg.pred_len]
        origin_W, R_local_W = walker_frames(obs)
        local = np.einsum("hij,htj->hti", R_local_W, fut - origin_W[:, None, :])
        feats.append(features(obs, cfg))
        targets.append((local - cv_local(obs, R_local_W, cfg.pred_len)).reshape(w.shape[0], -1))
    if not feats:
        return np.zeros((0, cfg.feature_dim), np.float32), np.zeros((0, 2 * cfg.pred_len), np.float32)
    return np.concatenate(feats).astype(np.float32), np.concatenate(targets).astype(np.float32)


def split_windows(
    per_file: Sequence[Sequence[np.ndarray]], val_fraction: float, gap: int
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Train / validation windows: the last ``val_fraction`` of each file's windows (in time) validate.

    ``gap`` windows between the two parts are dropped so that no step is in both.
    """
    train: list[np.ndarray] = []
    val: list[np.ndarray] = []
    for wins in per_file:
        n_val = int(round(len(wins) * val_fraction))
        cut = len(wins) - n_val
        train.extend(wins[: max(cut - gap, 0)])
        val.extend(wins[cut:])
    return train, val


def _mean_nll(net: ResmixNet, feats: torch.Tensor, targets: torch.Tensor, batch: int = 4096) -> float:
    total = 0.0
    with torch.no_grad():
        for i in range(0, feats.shape[0], batch):
            total += float(-net.distribution(feats[i : i + batch]).log_prob(targets[i : i + batch]).sum())
    return total / max(feats.shape[0], 1)


def train_resmix(
    per_file: Sequence[Sequence[np.ndarray]],
    cfg: ResmixTrainConfig,
    progress: bool = True,
) -> tuple[ResmixNet, ResmixTrainReport]:
    """Fit the network on the windows of the training files.

    Args:
        per_file: windows of each training file, in time order (see
            :func:`training.trajectories.windows_of`).
        cfg: hyper-parameters.
        progress: show a tqdm bar.

    Returns:
        the network with the best validation NLL (eval mode) and a report.

    Raises:
        ValueError: no training or no validation examples.
    """
    mcfg = cfg.model
    length = mcfg.obs_len + mcfg.pred_len
    if any(w.ndim != 3 or w.shape[1] != length for wins in per_file for w in wins):
        raise ValueError(f"every window must be (N, {length}, 2)")
    train_w, val_w = split_windows(per_file, cfg.val_fraction, gap=length)
    x_np, y_np = examples_of(train_w, mcfg)
    xv_np, yv_np = examples_of(val_w, mcfg)
    if x_np.shape[0] == 0 or xv_np.shape[0] == 0:
        raise ValueError("need training and validation examples (too few windows per file?)")
    rng = np.random.default_rng(cfg.seed)
    torch.manual_seed(cfg.seed)
    net = ResmixNet(mcfg)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(opt, factor=0.5, patience=max(cfg.patience // 3, 1))
    x, y = torch.as_tensor(x_np), torch.as_tensor(y_np)
    xv, yv = torch.as_tensor(xv_np), torch.as_tensor(yv_np)
    sign_x = torch.as_tensor(flip_signs(mcfg), dtype=torch.float32)
    sign_y = torch.as_tensor(np.tile([1.0, -1.0], mcfg.pred_len), dtype=torch.float32)
    start = time.perf_counter()
    best_nll, best_epoch, best_state, train_nll = float("inf"), 0, None, float("nan")
    epoch = 0
    bar = tqdm(total=cfg.max_epochs, desc="train resmix", unit="epoch", disable=not progress)
    for epoch in range(1, cfg.max_epochs + 1):
        net.train()
        order = torch.as_tensor(rng.permutation(x.shape[0]))
        total = 0.0
        for i in range(0, x.shape[0], cfg.batch_size):
            idx = order[i : i + cfg.batch_size]
            xb, yb = x[idx], y[idx]
            if cfg.flip:
                flip = torch.as_tensor(rng.random(idx.shape[0]) < 0.5)[:, None]
                xb = torch.where(flip, xb * sign_x, xb)
                yb = torch.where(flip, yb * sign_y, yb)
            loss = -net.distribution(xb).log_prob(yb).mean()
            opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(net.parameters(), 5.0)
            opt.step()
            total += float(loss.detach()) * idx.shape[0]
        train_nll = total / x.shape[0]
        net.eval()
        val_nll = _mean_nll(net, xv, yv)
        sched.step(val_nll)
        if val_nll < best_nll:
            best_nll, best_epoch = val_nll, epoch
            best_state = {k: v.detach().clone() for k, v in net.state_dict().items()}
        bar.update(1)
        bar.set_postfix(train_nll=f"{train_nll:.2f}", val_nll=f"{val_nll:.2f}", best=best_epoch)
        if epoch - best_epoch >= cfg.patience:
            break
    bar.close()
    if best_state is not None:
        net.load_state_dict(best_state)
    net.eval()
    report = ResmixTrainReport(
        epochs=epoch,
        best_epoch=best_epoch,
        train_examples=int(x.shape[0]),
        val_examples=int(xv.shape[0]),
        best_val_nll=best_nll,
        final_train_nll=train_nll,
        wall_s=time.perf_counter() - start,
        config={**{k: v for k, v in asdict(cfg).items() if k != "model"}, "model": mcfg.to_dict()},
    )
    return net, report

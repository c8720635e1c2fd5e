"""Social GAN networks in torch (Gupta et al., CVPR 2018, "Social GAN: Socially
Acceptable Trajectories with Generative Adversarial Networks").

The generator follows the paper's three parts:

1. an LSTM **encoder** per human over its observed displacements,
2. a **pooling module** (the paper's "PoolNet"): for every human ``i`` and every
   other human ``j`` of the same scene, the position of ``j`` relative to ``i``
   is embedded, concatenated with ``j``'s encoder state, passed through an MLP
   and max-pooled over ``j``,
3. a **noise-conditioned LSTM decoder**: the encoder state and the pooled
   vector are mixed by an MLP, a Gaussian noise vector ``z`` per human and
   sample is appended, and the decoder rolls out future displacements.

Pooling runs once, after encoding (the paper's released models do the same);
then every (human, sample) pair is decoded in one batched LSTM rollout, so a
whole scene with all its samples is one forward pass. The discriminator is an
LSTM over the whole (observed + future) displacement sequence.

Shapes use ``B`` scenes, ``N`` humans per scene (padded, with a boolean mask),
``K`` samples, ``T_obs`` observed positions and ``T_pred`` predicted steps.
All positions are in metres, one step is 0.4 s in the ETH/UCY protocol.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import torch
from torch import nn


@dataclass(frozen=True)
class SganConfig:
    """Sizes of the Social GAN networks (defaults are small, as in the paper).

    Attributes:
        obs_len: observed positions per human (8 in the ETH/UCY protocol).
        pred_len: predicted steps (12).
        embedding_dim: size of the displacement and relative-position embeddings.
        encoder_dim: encoder LSTM hidden size.
        decoder_dim: decoder LSTM hidden size (includes ``noise_dim``).
        noise_dim: size of the Gaussian noise vector per human and sample.
        pool_mlp_dim: hidden width of the pooling MLP.
        bottleneck_dim: size of the pooled vector.
        mlp_dim: hidden width of the context MLP.
        disc_dim: discriminator LSTM hidden size.
    """

    obs_len: int = 8
    pred_len: int = 12
    embedding_dim: int = 16
    encoder_dim: int = 32
    decoder_dim: int = 32
    noise_dim: int = 8
    pool_mlp_dim: int = 64
    bottleneck_dim: int = 32
    mlp_dim: int = 64
    disc_dim: int = 48

    def __post_init__(self) -> None:
        if self.obs_len < 2 or self.pred_len < 1:
            raise ValueError("obs_len must be >= 2 and pred_len >= 1")
        if not 0 <= self.noise_dim < self.decoder_dim:
            raise ValueError("noise_dim must be in [0, decoder_dim)")

    def to_dict(self) -> dict[str, int]:
        """Plain dict, for storing beside the weights."""
        return asdict(self)

    @staticmethod
    def from_dict(data: dict[str, Any]) -> SganConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ``TypeError``."""
        return SganConfig(**{k: int(v) for k, v in data.items()})


class PoolingModule(nn.Module):
    """The paper's pooling module: relative positions and neighbour states, max-pooled."""

    def __init__(self, cfg: SganConfig) -> None:
        super().__init__()
        self.rel_embed = nn.Linear(2, cfg.embedding_dim)
        self.mlp = nn.Sequential(
            nn.Linear(cfg.embedding_dim + cfg.encoder_dim, cfg.pool_mlp_dim),
            nn.ReLU(),
            nn.Linear(cfg.pool_mlp_dim, cfg.bottleneck_dim),
            nn.ReLU(),
        )

    def forward(self, last_pos: torch.Tensor, h_enc: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Pool over the humans of each scene.

        Args:
            last_pos: ``(B, N, 2)`` [m] last observed positions.
            h_enc: ``(B, N, D_enc)`` encoder states.
            mask: ``(B, N)`` True where a human exists.

        Returns:
            ``(B, N, D_bottleneck)`` pooled vectors (zero for padding).
        """
        rel = last_pos[:, None, :, :] - last_pos[:, :, None, :]  # (B, i, j, 2): j seen from i
        n = h_enc.shape[1]
        feats = torch.cat([self.rel_embed(rel), h_enc[:, None, :, :].expand(-1, n, -1, -1)], dim=-1)
        scores = self.mlp(feats)  # (B, i, j, D)
        # ReLU output is >= 0, so zeroing absent neighbours leaves the max unchanged.
        scores = scores * mask[:, None, :, None].to(scores.dtype)
        pooled = scores.max(dim=2).values
        return pooled * mask[:, :, None].to(pooled.dtype)


class Generator(nn.Module):
    """Encoder, pooling module and noise-conditioned decoder."""

    def __init__(self, cfg: SganConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.enc_embed = nn.Linear(2, cfg.embedding_dim)
        self.encoder = nn.LSTM(cfg.embedding_dim, cfg.encoder_dim, batch_first=True)
        self.pool = PoolingModule(cfg)
        self.context = nn.Sequential(
            nn.Linear(cfg.encoder_dim + cfg.bottleneck_dim, cfg.mlp_dim),
            nn.ReLU(),
            nn.Linear(cfg.mlp_dim, cfg.decoder_dim - cfg.noise_dim),
            nn.ReLU(),
        )
        self.dec_embed = nn.Linear(2, cfg.embedding_dim)
        self.decoder = nn.LSTMCell(cfg.embedding_dim, cfg.decoder_dim)
        self.head = nn.Linear(cfg.decoder_dim, 2)

    def encode(self, obs_pos: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Encode and pool once.

        Args:
            obs_pos: ``(B, N, T_obs, 2)`` [m] observed positions, oldest first.
            mask: ``(B, N)`` True where a human exists.

        Returns:
            ``(B, N, D_dec - D_noise)`` context vectors.
        """
        b, n, t_obs, _ = obs_pos.shape
        rel = (obs_pos[:, :, 1:] - obs_pos[:, :, :-1]).reshape(b * n, t_obs - 1, 2)
        _, (h, _) = self.encoder(self.enc_embed(rel))
        h_enc = h[-1].reshape(b, n, -1)
        pooled = self.pool(obs_pos[:, :, -1], h_enc, mask)
        ctx: torch.Tensor = self.context(torch.cat([h_enc, pooled], dim=-1))
        return ctx

    def decode(self, ctx: torch.Tensor, last_rel: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """Roll out future displacements for every (human, sample) pair at once.

        Args:
            ctx: ``(M, D_dec - D_noise)`` context per human.
            last_rel: ``(M, 2)`` [m] last observed displacement per human.
            noise: ``(M, K, D_noise)`` noise per human and sample.

        Returns:
            ``(M, K, T_pred, 2)`` [m] predicted displacements per step.
        """
        m, k, _ = noise.shape
        h = torch.cat([ctx[:, None, :].expand(-1, k, -1), noise], dim=-1).reshape(m * k, -1)
        c = torch.zeros_like(h)
        step = last_rel[:, None, :].expand(-1, k, -1).reshape(m * k, 2)
        out = []
        for _ in range(self.cfg.pred_len):
            h, c = self.decoder(self.dec_embed(step), (h, c))
            step = self.head(h)
            out.append(step)
        return torch.stack(out, dim=1).reshape(m, k, self.cfg.pred_len, 2)

    def forward(
        self,
        obs_pos: torch.Tensor,
        mask: torch.Tensor,
        samples: int,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """Sample futures for padded scenes.

        Args:
            obs_pos: ``(B, N, T_obs, 2)`` [m].
            mask: ``(B, N)`` True where a human exists.
            samples: K samples per human.
            generator: torch RNG for the noise (None: the global one).

        Returns:
            ``(B, N, K, T_pred, 2)`` [m] absolute future positions.
        """
        b, n = mask.shape
        ctx = self.encode(obs_pos, mask).reshape(b * n, -1)
        last_rel = (obs_pos[:, :, -1] - obs_pos[:, :, -2]).reshape(b * n, 2)
        noise = torch.randn(
            b * n, samples, self.cfg.noise_dim, generator=generator, device=obs_pos.device
        )
        disp = self.decode(ctx, last_rel, noise)
        pos = obs_pos[:, :, -1].reshape(b * n, 1, 1, 2) + torch.cumsum(disp, dim=2)
        return pos.reshape(b, n, samples, self.cfg.pred_len, 2)


class Discriminator(nn.Module):
    """Scores whole trajectories (observed + future) as real or generated."""

    def __init__(self, cfg: SganConfig) -> None:
        super().__init__()
        self.embed = nn.Linear(2, cfg.embedding_dim)
        self.encoder = nn.LSTM(cfg.embedding_dim, cfg.disc_dim, batch_first=True)
        self.classifier = nn.Sequential(
            nn.Linear(cfg.disc_dim, cfg.mlp_dim), nn.ReLU(), nn.Linear(cfg.mlp_dim, 1)
        )

    def forward(self, traj: torch.Tensor) -> torch.Tensor:
        """Real/fake logits.

        Args:
            traj: ``(M, T_obs + T_pred, 2)`` [m] positions.

        Returns:
            ``(M,)`` logits (positive: judged real).
        """
        rel = traj[:, 1:] - traj[:, :-1]
        _, (h, _) = self.encoder(self.embed(rel))
        logits: torch.Tensor = self.classifier(h[-1]).squeeze(-1)
        return logits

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

    def initial_states(self, ctx: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """Decoder initial states: context and noise side by side.

        Args:
            ctx: ``(M, D_dec - D_noise)`` context per human.
            noise: ``(M, K, D_noise)`` noise per human and sample.

        Returns:
            ``(M * K, D_dec)``, human-major.
        """
        m, k, _ = noise.shape
        return torch.cat([ctx[:, None, :].expand(-1, k, -1), noise], dim=-1).reshape(m * k, -1)

    def decode(self, h0: torch.Tensor, first_rel: torch.Tensor) -> torch.Tensor:
        """Roll out future displacements for every (human, sample) pair at once.

        Args:
            h0: ``(M, D_dec)`` initial decoder states.
            first_rel: ``(M, 2)`` [m] last observed displacement of each row's human.

        Returns:
            ``(M, T_pred, 2)`` [m] predicted displacements per step.
        """
        h, c = h0, torch.zeros_like(h0)
        step = first_rel
        out = []
        for _ in range(self.cfg.pred_len):
            h, c = self.decoder(self.dec_embed(step), (h, c))
            step = self.head(h)
            out.append(step)
        return torch.stack(out, dim=1)

    def forward(
        self,
        obs_pos: torch.Tensor,
        mask: torch.Tensor,
        samples: int,
        generator: torch.Generator | None = None,
        folded: FoldedDecoder | None = None,
    ) -> torch.Tensor:
        """Sample futures for padded scenes.

        Args:
            obs_pos: ``(B, N, T_obs, 2)`` [m].
            mask: ``(B, N)`` True where a human exists.
            samples: K samples per human.
            generator: torch RNG for the noise (None: the global one).
            folded: a :class:`FoldedDecoder` of this generator to decode with
                (inference only; the same result, faster).

        Returns:
            ``(B, N, K, T_pred, 2)`` [m] absolute future positions.
        """
        b, n = mask.shape
        ctx = self.encode(obs_pos, mask).reshape(b * n, -1)
        noise = torch.randn(
            b * n, samples, self.cfg.noise_dim, generator=generator, device=obs_pos.device
        )
        h0 = self.initial_states(ctx, noise)
        last_rel = (obs_pos[:, :, -1] - obs_pos[:, :, -2]).reshape(b * n, 1, 2)
        first_rel = last_rel.expand(-1, samples, -1).reshape(b * n * samples, 2)
        disp = (folded or self.decode)(h0, first_rel).reshape(b * n, samples, self.cfg.pred_len, 2)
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


class FoldedDecoder(nn.Module):
    """The generator's decoder with its feedback folded in, for fast inference.

    After the first step the decoder's input is ``dec_embed(head(h))``, a
    linear map of its own hidden state, so ``W_ih @ input`` equals
    ``W_ih W_embed W_head h + const``: that product joins the recurrent matrix
    ``W_hh`` and the remaining steps become an input-free LSTM, which torch
    runs as one fused ``nn.LSTM`` call instead of a Python loop. Mathematically
    the same as :meth:`Generator.decode` (up to float rounding); build it
    again if the generator's weights change.

    Args:
        gen: the trained generator to fold.
    """

    def __init__(self, gen: Generator) -> None:
        super().__init__()
        self.cfg = gen.cfg
        self.first_embed = gen.dec_embed
        self.first = gen.decoder
        self.head = gen.head
        d = gen.cfg.decoder_dim
        self.rest = nn.LSTM(1, d, batch_first=True)
        with torch.no_grad():
            w_ih, w_hh = gen.decoder.weight_ih, gen.decoder.weight_hh
            e_w, e_b = gen.dec_embed.weight, gen.dec_embed.bias
            o_w, o_b = gen.head.weight, gen.head.bias
            rest = dict(self.rest.named_parameters())
            rest["weight_ih_l0"].zero_()
            rest["weight_hh_l0"].copy_(w_hh + w_ih @ e_w @ o_w)
            rest["bias_ih_l0"].copy_(w_ih @ (e_w @ o_b + e_b) + gen.decoder.bias_ih)
            rest["bias_hh_l0"].copy_(gen.decoder.bias_hh)
        self.requires_grad_(False)

    def forward(self, h0: torch.Tensor, first_rel: torch.Tensor) -> torch.Tensor:
        """Displacements ``(M, T_pred, 2)`` [m] from initial states ``(M, D)`` and last displacements ``(M, 2)``."""
        h1, c1 = self.first(self.first_embed(first_rel), (h0, torch.zeros_like(h0)))
        if self.cfg.pred_len == 1:
            return self.head(h1)[:, None]
        zeros = h1.new_zeros(h1.shape[0], self.cfg.pred_len - 1, 1)
        rest, _ = self.rest(zeros, (h1[None], c1[None]))
        out: torch.Tensor = self.head(torch.cat([h1[:, None], rest], dim=1))
        return out

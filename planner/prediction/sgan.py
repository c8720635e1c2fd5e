"""Social GAN online predictor (Gupta et al., CVPR 2018).

Wraps the generator of :mod:`planner.prediction.sgan_model` as a
:class:`~planner.prediction.base.Predictor`:

1. **Resample in.** The planner's histories come at its own step (e.g. 0.1 s,
   up to ~33 rows, fewer for a newly seen human). Each history is linearly
   interpolated in time to the model's 8 positions at 0.4 s, ending at the
   newest row. Where a history is shorter than the 2.8 s the model looks back,
   the missing early positions are extrapolated backwards at the track's mean
   velocity over what is known (a single-row track is treated as standing
   still). So a short track is predicted as if it had walked steadily before
   it was seen; the predictor never drops it.
2. **Predict.** All humans of the request are one scene: they are encoded and
   pooled once, then every human x sample is decoded in one batched rollout.
3. **Resample out.** The 12 predicted positions (0.4 s to 4.8 s) are linearly
   interpolated, from the current position at t = 0, to the request's step
   ``dt_s`` and ``horizon_steps``. Past 4.8 s each sample is extrapolated at
   its own last predicted velocity (constant velocity beyond the model's
   horizon): an honest continuation, not a learned one.

Weights are a ``torch.save`` dict ``{"format", "config", "generator", "meta"}``
read with ``weights_only=True``; :func:`load_default_predictor` raises
:class:`WeightsError` when they are missing or unreadable, so the caller can
fall back to constant velocity explicitly.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from planner.prediction.base import Prediction, PredictionRequest
from planner.prediction.resample import (
    MODEL_STEP_S,
    predict_at_model_step,
    resample_futures,
    resample_histories,
)
from planner.prediction.sgan_model import FoldedDecoder, Generator, SganConfig

__all__ = [
    "DEFAULT_WEIGHTS",
    "MODEL_STEP_S",
    "SganPredictor",
    "WeightsError",
    "load_default_predictor",
    "load_generator",
    "load_predictor",
    "resample_futures",
    "resample_histories",
    "save_weights",
]

WEIGHTS_FORMAT = "peekpass-sgan-v1"
"""Tag stored in every weights file."""

DEFAULT_WEIGHTS = Path(__file__).resolve().parent / "weights" / "sgan_zara1.pt"
"""Shipped weights used online: the Zara1-held-out run (see docs/PREDICTOR.md)."""


class WeightsError(RuntimeError):
    """Social GAN weights are missing, unreadable or do not fit the model."""


def save_weights(path: Path, generator: Generator, meta: dict[str, Any]) -> None:
    """Write a generator and its provenance (command, data, seed, ...) to ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().clone() for k, v in generator.state_dict().items()}
    torch.save(
        {
            "format": WEIGHTS_FORMAT,
            "config": generator.cfg.to_dict(),
            "generator": state,
            "meta": meta,
        },
        path,
    )


def load_generator(path: Path, device: str | torch.device = "cpu") -> tuple[Generator, dict[str, Any]]:
    """Read a weights file written by :func:`save_weights`.

    Returns:
        the generator in eval mode, and its ``meta`` dict.

    Raises:
        WeightsError: missing file, not a torch file, wrong format tag, or
            tensors that do not match the stored configuration.
    """
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"Social GAN weights not found: {path}")
    try:
        blob = torch.load(path, map_location=device, weights_only=True)
    except Exception as exc:  # torch raises many types for a corrupt file
        raise WeightsError(f"cannot read Social GAN weights {path}: {exc}") from None
    if not isinstance(blob, dict) or blob.get("format") != WEIGHTS_FORMAT:
        raise WeightsError(f"{path} is not a {WEIGHTS_FORMAT} weights file")
    try:
        cfg = SganConfig.from_dict(dict(blob["config"]))
        gen = Generator(cfg)
        gen.load_state_dict(blob["generator"])
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise WeightsError(f"{path}: weights do not fit the model: {exc}") from None
    gen.to(device).eval()
    return gen, dict(blob.get("meta", {}))


class SganPredictor:
    """Social GAN as a planner :class:`~planner.prediction.base.Predictor`.

    Args:
        generator: trained generator (eval mode).
        meta: provenance of its weights.
        device: torch device to run on.
    """

    name = "sgan"

    def __init__(self, generator: Generator, meta: dict[str, Any] | None = None, device: str = "cpu") -> None:
        self.generator = generator
        self.folded = FoldedDecoder(generator).to(device)
        self.meta = meta or {}
        self.device = torch.device(device)

    def sample_model_steps(self, obs_W: np.ndarray, samples: int, seed: int | None) -> np.ndarray:
        """Run the model on one scene at its own step.

        Args:
            obs_W: ``(H, obs_len, 2)`` [m] positions at 0.4 s, oldest first.
            samples: S samples per human.
            seed: noise seed (None: nondeterministic).

        Returns:
            ``(H, S, pred_len, 2)`` [m] at 0.4 s .. 4.8 s.
        """
        gen = torch.Generator(device=self.device)
        if seed is None:
            gen.seed()
        else:
            gen.manual_seed(int(seed))
        # Centre the scene: the model sees only differences, this keeps float32 precise.
        origin = obs_W[:, -1].mean(axis=0)
        obs = torch.as_tensor(obs_W - origin, dtype=torch.float32, device=self.device)[None]
        mask = torch.ones(1, obs_W.shape[0], dtype=torch.bool, device=self.device)
        with torch.inference_mode():
            out = self.generator(obs, mask, samples, generator=gen, folded=self.folded)[0]
        result: np.ndarray = out.cpu().numpy().astype(np.float64) + origin
        return result

    def predict(self, request: PredictionRequest) -> Prediction:
        """Sample futures for all humans of the request in one batched call.

        Raises:
            ValueError: histories not ``(H, K, 2)`` with K >= 1, or non-finite.
        """
        return predict_at_model_step(request, self.name, self.generator.cfg.obs_len, self.sample_model_steps)


def load_predictor(weights_path: str | Path, device: str | None = None) -> SganPredictor:
    """A predictor from a weights file.

    Raises:
        WeightsError: see :func:`load_generator`.
    """
    dev = device or "cpu"
    gen, meta = load_generator(Path(weights_path), dev)
    return SganPredictor(gen, meta, dev)


def load_default_predictor(
    weights_path: str | Path | None = None,
    device: str | None = None,
    torch_threads: int | None = 1,
) -> SganPredictor:
    """The predictor the planner uses online (``make_predictor("sgan")``).

    Args:
        weights_path: weights file; None uses the shipped :data:`DEFAULT_WEIGHTS`.
        device: torch device; None runs on the CPU (the planner's per-tick
            batch is tiny, where a GPU's launch overhead does not pay).
        torch_threads: if set, ``torch.set_num_threads`` for the process. One
            thread is the fastest for these small tensors and leaves the other
            cores to the planner and simulator; None leaves torch's setting.

    Raises:
        WeightsError: missing or corrupt weights (the caller falls back to CV).
    """
    predictor = load_predictor(weights_path or DEFAULT_WEIGHTS, device)
    if torch_threads is not None:
        torch.set_num_threads(torch_threads)
    return predictor

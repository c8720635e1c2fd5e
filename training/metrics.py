"""Accuracy and calibration of sampled trajectory predictors.

The ETH/UCY protocol of Social GAN (Gupta et al., CVPR 2018): observe 8 steps
(3.2 s), predict 12 (4.8 s), draw 20 samples and score the best one:

- **minADE / minFDE** [m]: per human, the smallest mean (ADE) and final (FDE)
  displacement error among the samples, averaged over humans. This per-human
  best-of-N is what most later work (and CVM-S, Schöller et al., RA-L 2020)
  reports.
- **joint minADE / minFDE** [m]: the stricter variant of the Social GAN
  reference code, which picks, per window, the one sample index whose error
  *summed over the window's humans* is smallest.
- **KDE NLL** [nats]: calibration of the sample distribution (Ivanovic &
  Pavone, Trajectron, ICCV 2019): at each future step a Gaussian kernel density
  estimate is fitted to the samples (Scott's bandwidth, covariance plus
  1e-6 m^2 to stay proper when samples coincide), and the negative log
  density of the true position is averaged over steps and humans; each log
  density is clipped at -20 as Trajectron++ does, so one hopeless case cannot
  dominate. Lower is better; a predictor whose spread matches its errors
  scores lower than an over- or under-confident one.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from planner.prediction.base import PredictionRequest, Predictor

OBS_LEN = 8
PRED_LEN = 12
STEP_S = 0.4
LOG_DENSITY_FLOOR = -20.0
"""Clip for the per-step log density in the KDE NLL [nats]."""


@dataclass(frozen=True)
class EvalResult:
    """Scores of one predictor on one set of windows."""

    predictor: str
    windows: int
    humans: int
    samples: int
    min_ade_m: float
    min_fde_m: float
    joint_min_ade_m: float
    joint_min_fde_m: float
    kde_nll: float
    wall_s: float

    def to_dict(self) -> dict[str, object]:
        """Plain dict for JSON output."""
        return asdict(self)


def kde_log_density(samples: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Log density of ``truth`` under a Gaussian KDE of ``samples``, batched.

    Args:
        samples: ``(M, S, 2)`` [m] samples per case.
        truth: ``(M, 2)`` [m] one query point per case.

    Returns:
        ``(M,)`` log densities [nats, per m^2], unclipped.
    """
    m, s, _ = samples.shape
    centred = samples - samples.mean(axis=1, keepdims=True)
    cov = np.einsum("msi,msj->mij", centred, centred) / max(s - 1, 1)
    bw = cov * s ** (-2.0 / 6.0) + 1e-6 * np.eye(2)  # Scott's factor n^(-1/(d+4)), squared
    inv = np.linalg.inv(bw)
    _, logdet = np.linalg.slogdet(bw)
    diff = truth[:, None, :] - samples  # (M, S, 2)
    maha = np.einsum("msi,mij,msj->ms", diff, inv, diff)
    log_k = -0.5 * maha - np.log(2.0 * np.pi) - 0.5 * logdet[:, None]
    top = log_k.max(axis=1, keepdims=True)
    result: np.ndarray = top[:, 0] + np.log(np.exp(log_k - top).mean(axis=1))
    return result


def evaluate(predictor: Predictor, windows: Sequence[np.ndarray], samples: int = 20, seed: int = 0) -> EvalResult:
    """Score ``predictor`` on ``(N, 20, 2)`` windows (one request per window).

    Args:
        predictor: any :class:`~planner.prediction.base.Predictor`.
        windows: ETH/UCY windows of 8 observed + 12 future positions at 0.4 s.
        samples: samples per human (best-of-N).
        seed: base seed; window ``i`` uses ``seed + i``.

    Raises:
        ValueError: no windows, or a window of the wrong shape.
    """
    if not windows:
        raise ValueError("no windows to evaluate")
    ade, fde, nll, joint_ade, joint_fde = [], [], [], [], []
    start = time.perf_counter()
    for i, w in enumerate(windows):
        if w.ndim != 3 or w.shape[1:] != (OBS_LEN + PRED_LEN, 2):
            raise ValueError(f"window {i} has shape {w.shape}, expected (N, 20, 2)")
        request = PredictionRequest(
            histories_W=w[:, :OBS_LEN], dt_s=STEP_S, horizon_steps=PRED_LEN, samples=samples, seed=seed + i
        )
        pred = predictor.predict(request).samples_W  # (N, S, T, 2)
        truth = w[:, OBS_LEN:]
        err = np.linalg.norm(pred - truth[:, None], axis=-1)  # (N, S, T)
        per_ade, per_fde = err.mean(axis=-1), err[:, :, -1]  # (N, S)
        ade.append(per_ade.min(axis=1))
        fde.append(per_fde.min(axis=1))
        n = w.shape[0]
        joint_ade.append(per_ade.sum(axis=0).min() / n * np.ones(n))
        joint_fde.append(per_fde.sum(axis=0).min() / n * np.ones(n))
        flat = np.transpose(pred, (0, 2, 1, 3)).reshape(-1, pred.shape[1], 2)
        logp = kde_log_density(flat, truth.reshape(-1, 2))
        nll.append(-np.maximum(logp, LOG_DENSITY_FLOOR).reshape(n, -1).mean(axis=1))
    return EvalResult(
        predictor=getattr(predictor, "name", type(predictor).__name__),
        windows=len(windows),
        humans=int(sum(w.shape[0] for w in windows)),
        samples=samples,
        min_ade_m=float(np.concatenate(ade).mean()),
        min_fde_m=float(np.concatenate(fde).mean()),
        joint_min_ade_m=float(np.concatenate(joint_ade).mean()),
        joint_min_fde_m=float(np.concatenate(joint_fde).mean()),
        kde_nll=float(np.concatenate(nll).mean()),
        wall_s=time.perf_counter() - start,
    )


def format_table(results: Sequence[EvalResult]) -> str:
    """A plain-text table, one row per predictor."""
    head = f"{'predictor':<10} {'humans':>7} {'minADE':>7} {'minFDE':>7} {'jADE':>6} {'jFDE':>6} {'KDE-NLL':>8}"
    rows = [head]
    for r in results:
        rows.append(
            f"{r.predictor:<10} {r.humans:>7} {r.min_ade_m:>7.3f} {r.min_fde_m:>7.3f} "
            f"{r.joint_min_ade_m:>6.3f} {r.joint_min_fde_m:>6.3f} {r.kde_nll:>8.3f}"
        )
    rows.append(f"best of {results[0].samples} samples; distances in m, NLL in nats")
    return "\n".join(rows)

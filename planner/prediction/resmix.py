"""Residual mixture predictor ("resmix"): constant velocity plus a learned,
multi-modal correction, in each walker's own frame.

The constant-velocity model is a strong pedestrian baseline (Schöller et al.,
"What the Constant Velocity Model Can Teach Us About Pedestrian Motion
Prediction", RA-L 2020). This predictor keeps it as the backbone and learns
only what it gets wrong, as a mixture density network (Bishop 1994) over the
whole 12-step future, in the line of the Gaussian-mixture outputs of
Trajectron++ (Salzmann et al., ECCV 2020):

1. **Walker frame.** Origin at the last observed position, x-axis along the
   last observed displacement (the one CVM-S extrapolates). All inputs and
   outputs live in this frame, so the model is rotation- and
   translation-invariant by construction.
2. **Features.** The walker's 7 observed velocities, and for up to
   ``neighbours`` nearest other walkers within :data:`NEIGHBOUR_RADIUS_M`
   their relative position and velocity (social context, nearest first).
3. **Output.** An MLP gives ``components`` Gaussian components over the
   24 residual coordinates (future minus the constant-velocity
   extrapolation). Each component's mean and ``rank`` covariance factors are
   smooth polynomials in time (no constant term: the residual starts at
   zero); a diagonal term (a quadratic in time, through a softplus) keeps the
   density proper. So a sample is ``cv + mean_k + F_k eps + sqrt(d_k) eta``
   with ``eps ~ N(0, I_rank)``: whole-trajectory modes (keep going, slow
   down, veer) with a spread that grows the way the data's errors do.

Inference is plain numpy (no torch at run time); the weights file is an
``.npz`` (no pickle). Training lives in :mod:`training.resmix_training`.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.prediction.base import Prediction, PredictionRequest
from planner.prediction.resample import MODEL_STEP_S, predict_at_model_step

WEIGHTS_FORMAT = "peekpass-resmix-v1"
"""Tag stored in every weights file."""

DEFAULT_WEIGHTS = Path(__file__).resolve().parent / "weights" / "resmix_zara1.npz"
"""Shipped weights used online: the Zara1-held-out run (see docs/PREDICTOR.md)."""

NEIGHBOUR_RADIUS_M = 6.0
"""Other walkers farther than this from a walker are not among its features [m]."""

NEIGHBOUR_SCALE_M = 3.0
"""Relative positions are divided by this before they enter the network [m]."""

MIN_HEADING_STEP_M = 0.02
"""A last displacement shorter than this does not define the walker frame [m]."""

MIN_VARIANCE_M2 = 1e-4
"""Floor of the diagonal variance of every component [m^2]."""

VARIANCE_OFFSET = 3.0
"""Subtracted before the softplus of the diagonal variance (small spread at init)."""


class WeightsError(RuntimeError):
    """Resmix weights are missing, unreadable or do not fit the model."""


@dataclass(frozen=True)
class ResmixConfig:
    """Sizes of the residual mixture network.

    Attributes:
        obs_len: observed positions per walker (8 at 0.4 s in ETH/UCY).
        pred_len: predicted steps (12).
        neighbours: nearest other walkers in the features.
        hidden: width of each hidden layer.
        layers: number of hidden layers (ReLU).
        components: mixture components.
        rank: covariance factors per component.
        mean_basis: polynomial degree of the means and factors in time.
        var_basis: polynomial terms (1, t, t^2, ...) of the diagonal variance.
    """

    obs_len: int = 8
    pred_len: int = 12
    neighbours: int = 6
    hidden: int = 96
    layers: int = 2
    components: int = 8
    rank: int = 3
    mean_basis: int = 4
    var_basis: int = 3

    def __post_init__(self) -> None:
        if self.obs_len < 2 or self.pred_len < 1:
            raise ValueError("obs_len must be >= 2 and pred_len >= 1")
        for label in ("neighbours", "rank"):
            if getattr(self, label) < 0:
                raise ValueError(f"{label} must be >= 0")
        for label in ("hidden", "layers", "components", "mean_basis", "var_basis"):
            if getattr(self, label) < 1:
                raise ValueError(f"{label} must be >= 1")

    @property
    def feature_dim(self) -> int:
        """Input size: 2 per observed velocity, 5 per neighbour slot."""
        return 2 * (self.obs_len - 1) + 5 * self.neighbours

    @property
    def output_dim(self) -> int:
        """Output size: per component a logit, mean, factor and variance coefficients."""
        per = 1 + 2 * self.mean_basis * (1 + self.rank) + 2 * self.var_basis
        return self.components * per

    def to_dict(self) -> dict[str, int]:
        """Plain dict, for storing beside the weights."""
        return asdict(self)

    @staticmethod
    def from_dict(data: dict[str, Any]) -> ResmixConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ``TypeError``."""
        return ResmixConfig(**{k: int(v) for k, v in data.items()})


def flip_signs(cfg: ResmixConfig) -> np.ndarray:
    """``(F,)`` signs that mirror a feature vector across the walker's x-axis."""
    own = np.tile([1.0, -1.0], cfg.obs_len - 1)
    neigh = np.tile([1.0, -1.0, 1.0, -1.0, 1.0], cfg.neighbours)
    return np.concatenate([own, neigh])


def walker_frames(obs_W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Origin and world-to-walker rotation of each walker.

    Args:
        obs_W: ``(H, L, 2)`` [m] observed positions at the model step, oldest first.

    Returns:
        ``origin_W`` ``(H, 2)`` [m] (the last position) and ``R_local_W``
        ``(H, 2, 2)`` with ``v_local = R_local_W @ v_W``; the x-axis follows
        the last displacement, else the whole observed displacement, else
        the world x-axis (a walker standing still).
    """
    last = obs_W[:, -1] - obs_W[:, -2]
    whole = obs_W[:, -1] - obs_W[:, 0]
    norm_last = np.hypot(last[:, 0], last[:, 1])
    norm_whole = np.hypot(whole[:, 0], whole[:, 1])
    heading = np.where(
        (norm_last >= MIN_HEADING_STEP_M)[:, None],
        last / np.maximum(norm_last, 1e-12)[:, None],
        np.where((norm_whole >= MIN_HEADING_STEP_M)[:, None], whole / np.maximum(norm_whole, 1e-12)[:, None], [1.0, 0.0]),
    )
    c, s = heading[:, 0], heading[:, 1]
    R_local_W = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], axis=1)
    return obs_W[:, -1].copy(), R_local_W


def features(obs_W: np.ndarray, cfg: ResmixConfig) -> np.ndarray:
    """``(H, F)`` network inputs of every walker of one scene (see the module docstring).

    Args:
        obs_W: ``(H, obs_len, 2)`` [m] observed positions at 0.4 s, oldest first.
        cfg: the network sizes (``neighbours``).
    """
    h = obs_W.shape[0]
    origin_W, R_local_W = walker_frames(obs_W)
    disp_W = np.diff(obs_W, axis=1)  # (H, L-1, 2)
    own = np.einsum("hij,hlj->hli", R_local_W, disp_W) / MODEL_STEP_S
    out = np.zeros((h, cfg.feature_dim))
    out[:, : own.shape[1] * 2] = own.reshape(h, -1)
    k = min(cfg.neighbours, h - 1)
    if k <= 0:
        return out
    rel_W = origin_W[None, :, :] - origin_W[:, None, :]  # (H, H, 2): j relative to i
    dist = np.hypot(rel_W[..., 0], rel_W[..., 1])
    np.fill_diagonal(dist, np.inf)
    order = np.argsort(dist, axis=1)[:, :k]  # (H, k)
    rows = np.arange(h)[:, None]
    near = dist[rows, order] <= NEIGHBOUR_RADIUS_M  # (H, k)
    rel_vel_W = (disp_W[None, :, -1] - disp_W[:, None, -1]) / MODEL_STEP_S  # (H, H, 2)
    pos_local = np.einsum("hij,hkj->hki", R_local_W, rel_W[rows, order]) / NEIGHBOUR_SCALE_M
    vel_local = np.einsum("hij,hkj->hki", R_local_W, rel_vel_W[rows, order])
    slots = np.concatenate([pos_local, vel_local, np.ones((h, k, 1))], axis=-1) * near[..., None]
    start = 2 * (cfg.obs_len - 1)
    out[:, start : start + 5 * k] = slots.reshape(h, -1)
    return out


def cv_local(obs_W: np.ndarray, R_local_W: np.ndarray, pred_len: int) -> np.ndarray:
    """``(H, T, 2)`` [m] the constant-velocity extrapolation in each walker's frame."""
    last_local = np.einsum("hij,hj->hi", R_local_W, obs_W[:, -1] - obs_W[:, -2])
    steps = np.arange(1, pred_len + 1, dtype=float)
    result: np.ndarray = steps[None, :, None] * last_local[:, None, :]
    return result


def time_bases(cfg: ResmixConfig) -> tuple[np.ndarray, np.ndarray]:
    """Polynomial bases in ``tau = (t + 1) / T``: means ``(nb, T)`` (tau^1..), variances ``(nv, T)`` (tau^0..)."""
    tau = np.arange(1, cfg.pred_len + 1) / cfg.pred_len
    mean = np.stack([tau**j for j in range(1, cfg.mean_basis + 1)])
    var = np.stack([tau**j for j in range(cfg.var_basis)])
    return mean, var


def decode_head(
    out: Any,
    cfg: ResmixConfig,
    mean_basis: Any,
    var_basis: Any,
    softplus: Callable[[Any], Any],
) -> tuple[Any, Any, Any, Any]:
    """Mixture parameters from the network's last layer (numpy arrays or torch tensors).

    Args:
        out: ``(H, output_dim)`` network outputs.
        cfg: network sizes.
        mean_basis: ``(nb, T)`` from :func:`time_bases`, same array type as ``out``.
        var_basis: ``(nv, T)``.
        softplus: elementwise softplus of that array type.

    Returns:
        ``logits (H, M)``, ``loc (H, M, T, 2)`` [m], ``factor (H, M, r, T, 2)`` [m]
        and ``diag (H, M, T, 2)`` [m^2], in the walker frame, relative to constant velocity.
    """
    h, m, r = out.shape[0], cfg.components, cfg.rank
    nb, nv = cfg.mean_basis, cfg.var_basis
    cuts = np.cumsum([m, m * 2 * nb, m * r * 2 * nb])
    logits = out[:, : cuts[0]]
    loc = (out[:, cuts[0] : cuts[1]].reshape(h, m, 2, nb) @ mean_basis).swapaxes(-1, -2)
    factor = (out[:, cuts[1] : cuts[2]].reshape(h, m, r, 2, nb) @ mean_basis).swapaxes(-1, -2)
    raw_var = (out[:, cuts[2] :].reshape(h, m, 2, nv) @ var_basis).swapaxes(-1, -2)
    diag = softplus(raw_var - VARIANCE_OFFSET) + MIN_VARIANCE_M2
    return logits, loc, factor, diag


def _softplus(x: np.ndarray) -> np.ndarray:
    result: np.ndarray = np.logaddexp(0.0, x)
    return result


class ResmixPredictor:
    """The residual mixture as a planner :class:`~planner.prediction.base.Predictor`.

    Args:
        cfg: network sizes.
        layers: ``[(W, b), ...]`` with ``W`` of shape ``(out, in)``, hidden layers ReLU.
        meta: provenance of the weights.
        mean_sample: make sample 0 of every walker the mixture's mean (the
            expected future, no noise), so that one sample of the scene is
            "everyone does the expected thing"; the others are random draws.
            (Chosen over the most likely component's mean on the validation
            split of the training scenes, not on a held-out scene.)
    """

    name = "resmix"

    def __init__(
        self,
        cfg: ResmixConfig,
        layers: Sequence[tuple[np.ndarray, np.ndarray]],
        meta: dict[str, Any] | None = None,
        mean_sample: bool = True,
    ) -> None:
        dims = [cfg.feature_dim] + [cfg.hidden] * cfg.layers + [cfg.output_dim]
        if len(layers) != len(dims) - 1:
            raise ValueError(f"expected {len(dims) - 1} layers, got {len(layers)}")
        for i, (w, b) in enumerate(layers):
            if w.shape != (dims[i + 1], dims[i]) or b.shape != (dims[i + 1],):
                raise ValueError(f"layer {i}: W {w.shape}, b {b.shape} do not fit {dims[i]} -> {dims[i + 1]}")
        self.cfg = cfg
        self.layers = [(np.asarray(w, dtype=np.float64).T.copy(), np.asarray(b, dtype=np.float64)) for w, b in layers]
        self.meta = meta or {}
        self.mean_sample = mean_sample
        self._mean_basis, self._var_basis = time_bases(cfg)

    def mixture(self, obs_W: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Mixture parameters of one scene (see :func:`decode_head`)."""
        x = features(obs_W, self.cfg)
        for i, (w_t, b) in enumerate(self.layers):
            x = x @ w_t + b
            if i < len(self.layers) - 1:
                x = np.maximum(x, 0.0)
        return decode_head(x, self.cfg, self._mean_basis, self._var_basis, _softplus)

    def sample_model_steps(self, obs_W: np.ndarray, samples: int, seed: int | None) -> np.ndarray:
        """Sample one scene at the model's own step.

        Args:
            obs_W: ``(H, obs_len, 2)`` [m] positions at 0.4 s, oldest first.
            samples: S samples per walker.
            seed: noise seed (None: nondeterministic).

        Returns:
            ``(H, S, pred_len, 2)`` [m] at 0.4 s .. 4.8 s, world frame.
        """
        h = obs_W.shape[0]
        logits, loc, factor, diag = self.mixture(obs_W)
        probs = np.exp(logits - logits.max(axis=1, keepdims=True))
        cdf = np.cumsum(probs / probs.sum(axis=1, keepdims=True), axis=1)
        rng = np.random.default_rng(seed)
        u = rng.random((h, samples))
        comp = np.minimum((u[..., None] > cdf[:, None, :]).sum(-1), self.cfg.components - 1)  # (H, S)
        rows = np.arange(h)[:, None]
        eps = rng.standard_normal((h, samples, self.cfg.rank))
        eta = rng.standard_normal((h, samples, self.cfg.pred_len, 2))
        residual = (
            loc[rows, comp]
            + np.einsum("hsr,hsrtc->hstc", eps, factor[rows, comp])
            + np.sqrt(diag[rows, comp]) * eta
        )
        if self.mean_sample:
            weights = probs / probs.sum(axis=1, keepdims=True)
            residual[:, 0] = np.einsum("hm,hmtc->htc", weights, loc)
        origin_W, R_local_W = walker_frames(obs_W)
        local = cv_local(obs_W, R_local_W, self.cfg.pred_len)[:, None] + residual  # (H, S, T, 2)
        world: np.ndarray = np.einsum("hstj,hjk->hstk", local, R_local_W) + origin_W[:, None, None, :]
        return world

    def predict(self, request: PredictionRequest) -> Prediction:
        """Sample futures for all walkers of the request in one batched call.

        Raises:
            ValueError: histories not ``(H, K, 2)`` with K >= 1, or non-finite.
        """
        return predict_at_model_step(request, self.name, self.cfg.obs_len, self.sample_model_steps)


def save_weights(
    path: Path, cfg: ResmixConfig, layers: Sequence[tuple[np.ndarray, np.ndarray]], meta: dict[str, Any]
) -> None:
    """Write a network (float32) and its provenance (command, data, seed, ...) to an ``.npz``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {
        "format": np.array(WEIGHTS_FORMAT),
        "config": np.array(json.dumps(cfg.to_dict())),
        "meta": np.array(json.dumps(meta)),
    }
    for i, (w, b) in enumerate(layers):
        arrays[f"w{i}"] = np.asarray(w, dtype=np.float32)
        arrays[f"b{i}"] = np.asarray(b, dtype=np.float32)
    with path.open("wb") as fh:
        np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]  # numpy stubs type **kwds as bool


def load_predictor(path: str | Path) -> ResmixPredictor:
    """A predictor from a weights file written by :func:`save_weights`.

    Raises:
        WeightsError: missing file, not an npz, wrong format tag, or arrays
            that do not fit the stored configuration.
    """
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"resmix weights not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as blob:
            data = {k: blob[k] for k in blob.files}
    except Exception as exc:  # numpy raises several types for a corrupt file
        raise WeightsError(f"cannot read resmix weights {path}: {exc}") from None
    if "format" not in data or str(data["format"]) != WEIGHTS_FORMAT:
        raise WeightsError(f"{path} is not a {WEIGHTS_FORMAT} weights file")
    try:
        cfg = ResmixConfig.from_dict(json.loads(str(data["config"])))
        n = cfg.layers + 1
        layers = [(data[f"w{i}"], data[f"b{i}"]) for i in range(n)]
        return ResmixPredictor(cfg, layers, json.loads(str(data["meta"])))
    except (KeyError, TypeError, ValueError) as exc:
        raise WeightsError(f"{path}: weights do not fit the model: {exc}") from None


def load_default_predictor(weights_path: str | Path | None = None) -> ResmixPredictor:
    """The predictor the planner uses online (``make_predictor("resmix")``).

    Raises:
        WeightsError: missing or corrupt weights (the caller falls back to CV).
    """
    return load_predictor(weights_path or DEFAULT_WEIGHTS)

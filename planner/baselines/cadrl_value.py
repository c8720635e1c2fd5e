"""CADRL's value network: a torch MLP for training, a numpy copy for planning.

Chen et al. 2017 ("Decentralized non-communicating multiagent collision
avoidance with deep reinforcement learning") approximate the value of a
two-agent joint state, ``V(s) = gamma^(t_g * v_pref)``, with a fully
connected network of three hidden ReLU layers (150, 100, 100). The same
shape is used here, with a fixed input normalisation (feature mean and
standard deviation of the imitation data) stored beside the weights.

The planner evaluates hundreds of joint states per tick; a numpy forward pass
of the small network (``NumpyValue``) does that in well under a millisecond
without torch's per-call overhead, on one BLAS thread (threadpoolctl: a
multi-threaded BLAS on a tiny product mostly waits for its threads, badly so
on a busy machine), and keeps planning free of torch's global thread
settings. Weights are written with ``torch.save`` as a plain dict of
tensors (loaded back with ``weights_only=True``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from threadpoolctl import ThreadpoolController
from torch import nn

from planner.baselines.cadrl_state import N_FEATURES

#: Shipped weights.
DEFAULT_WEIGHTS = Path(__file__).resolve().parent / "weights" / "cadrl.pt"
HIDDEN = (150, 100, 100)


class ValueNetwork(nn.Module):
    """``V(s)`` over normalised joint states ``(..., N_FEATURES)``."""

    def __init__(self, mean: np.ndarray | None = None, std: np.ndarray | None = None) -> None:
        super().__init__()
        sizes = (N_FEATURES, *HIDDEN)
        layers: list[nn.Module] = []
        for a, b in zip(sizes[:-1], sizes[1:], strict=True):
            layers += [nn.Linear(a, b), nn.ReLU()]
        layers.append(nn.Linear(sizes[-1], 1))
        self.mlp = nn.Sequential(*layers)
        m = np.zeros(N_FEATURES) if mean is None else mean
        s = np.ones(N_FEATURES) if std is None else std
        self.register_buffer("mean", torch.as_tensor(m, dtype=torch.float32))
        self.register_buffer("std", torch.as_tensor(np.maximum(s, 1e-3), dtype=torch.float32))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        mean: torch.Tensor = self.mean  # type: ignore[assignment]
        std: torch.Tensor = self.std  # type: ignore[assignment]
        out: torch.Tensor = self.mlp((x - mean) / std).squeeze(-1)
        return out


class NumpyValue:
    """Numpy forward pass of a trained ``ValueNetwork``."""

    def __init__(self, state: dict[str, Any]) -> None:
        self.mean = np.asarray(state["mean"], dtype=np.float64)
        self.std = np.asarray(state["std"], dtype=np.float64)
        self.layers: list[tuple[np.ndarray, np.ndarray]] = []
        k = 0
        while f"mlp.{k}.weight" in state:
            w = np.asarray(state[f"mlp.{k}.weight"], dtype=np.float64)
            b = np.asarray(state[f"mlp.{k}.bias"], dtype=np.float64)
            self.layers.append((w.T.copy(), b))
            k += 2
        if not self.layers:
            raise ValueError("no layers in the CADRL weights")
        self._threads = ThreadpoolController()

    @staticmethod
    def from_network(net: ValueNetwork) -> NumpyValue:
        return NumpyValue({k: v.detach().cpu().numpy() for k, v in net.state_dict().items()})

    def __call__(self, features: np.ndarray) -> np.ndarray:
        """Values ``(...)`` of joint states ``(..., N_FEATURES)``."""
        x = (np.asarray(features, dtype=np.float64) - self.mean) / self.std
        shape = x.shape[:-1]
        h = x.reshape(-1, x.shape[-1])
        # a few hundred rows: one BLAS thread is fastest, and does not fight the control loop
        with self._threads.limit(limits=1, user_api="blas"):
            for i, (w, b) in enumerate(self.layers):
                h = h @ w + b
                if i < len(self.layers) - 1:
                    np.maximum(h, 0.0, out=h)
        return np.asarray(h.reshape(shape))


def save_weights(net: ValueNetwork, path: str | Path, meta: dict[str, float | int | str]) -> Path:
    """Write the network and its training recipe (``meta``) to ``path``."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    payload: dict[str, Any] = {"state_dict": {k: v.detach().cpu() for k, v in net.state_dict().items()}}
    payload["meta"] = dict(meta)
    torch.save(payload, out)
    return out


def load_weights(path: str | Path) -> tuple[NumpyValue, dict[str, Any]]:
    """Read weights written by ``save_weights``.

    Raises:
        FileNotFoundError: no file at ``path``.
        ValueError: the file holds no CADRL network.
    """
    payload = torch.load(Path(path), map_location="cpu", weights_only=True)
    if not isinstance(payload, dict) or "state_dict" not in payload:
        raise ValueError(f"{path} holds no CADRL value network")
    state = {k: v.numpy() for k, v in payload["state_dict"].items()}
    return NumpyValue(state), dict(payload.get("meta", {}))


def load_network(path: str | Path) -> ValueNetwork:
    """A trainable ``ValueNetwork`` with the weights at ``path`` (to continue training)."""
    payload = torch.load(Path(path), map_location="cpu", weights_only=True)
    net = ValueNetwork()
    net.load_state_dict(payload["state_dict"])
    return net

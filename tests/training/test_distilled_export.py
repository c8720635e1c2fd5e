"""The shipped numpy forward pass is the trained torch network: same logits, same choices."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from planner.distilled.policy import FEATURE_SIZE, LABELS, DistilledPolicy, GuardCaps  # noqa: E402
from training.distilled import PolicyNet, _export  # noqa: E402


def test_the_exported_numpy_policy_computes_the_torch_networks_logits(tmp_path) -> None:  # type: ignore[no-untyped-def]
    torch.manual_seed(3)
    net = PolicyNet(classes=35, hidden=64).eval()
    rng = np.random.default_rng(3)
    mean = rng.normal(size=FEATURE_SIZE)
    scale = rng.uniform(0.5, 2.0, size=FEATURE_SIZE)
    x = rng.normal(size=(64, FEATURE_SIZE)).astype(np.float32)
    policy = _export(net, mean, scale, GuardCaps(0.1, 0.2, 0.3, 0.4))
    policy.save(tmp_path / "p.npz")
    loaded = DistilledPolicy.load(tmp_path / "p.npz")
    with torch.no_grad():
        want_a, want_l = net(torch.from_numpy(((x - mean) / scale).astype(np.float32)))
    got_a, got_l = loaded.logits(x)
    assert got_a.shape == (64, 35) and got_l.shape == (64, len(LABELS))
    np.testing.assert_allclose(got_a, want_a.numpy(), rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(got_l, want_l.numpy(), rtol=1e-4, atol=1e-4)
    assert (got_a.argmax(axis=1) == want_a.numpy().argmax(axis=1)).mean() >= 0.98

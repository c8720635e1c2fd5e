"""What the recording library reads of the app's settings: how much of each tick a frame keeps.

The dashboard frame (``recording.frames``) and the recorded scene
(``recording.convert``) decimate a tick's candidates, prediction samples,
Psi rollouts, contingency points and time steps by counts the app configures
(``app.settings.Settings``, ``PEEKPASS_STREAM_*``). The library sits below the
app and the headless runners, so it names only those counts: ``StreamSettings``
is what it reads (the app's ``Settings`` has every field), ``StreamDecimation``
the defaults, the same as ``Settings``'s, for a caller without app settings.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol


class StreamSettings(Protocol):
    """The stream's decimation counts (the ``stream_*`` fields of ``app.settings.Settings``)."""

    @property
    def stream_candidates(self) -> int:
        """Candidates kept per frame, best first."""
        ...

    @property
    def stream_samples(self) -> int:
        """Prediction samples kept per human."""
        ...

    @property
    def stream_psi(self) -> int:
        """Psi rollouts kept."""
        ...

    @property
    def stream_front(self) -> int:
        """Points of the fail-safe law's front kept."""
        ...

    @property
    def stream_time_stride(self) -> int:
        """Every ``stream_time_stride``-th time step of the predictions and rollouts."""
        ...


@dataclass(frozen=True)
class StreamDecimation:
    """Decimation counts with ``app.settings.Settings``'s defaults (a ``StreamSettings``)."""

    stream_candidates: int = 12
    stream_samples: int = 6
    stream_psi: int = 40
    stream_front: int = 300
    stream_time_stride: int = 2

"""Pedestrian trajectory files: parsing, scenes, fixed-length windows, batches.

Reads the four-column text format of the ETH (Pellegrini et al., ICCV 2009) and
UCY (Lerner et al., 2007) pedestrian datasets as used by Social GAN (Gupta et
al., CVPR 2018)::

    frame_id <whitespace> pedestrian_id <whitespace> x_metres <whitespace> y_metres

Consecutive annotated frames are one step (0.4 s) apart. A *window* is
``obs_len + pred_len`` consecutive steps (8 + 12) of one scene; it holds every
pedestrian present at all of those steps. Frames are placed on an integer step
grid from the file's frame spacing, so a gap in the annotation is never
silently bridged.

Leave-one-scene-out uses the four test scenes of the Social GAN protocol:
``eth`` (biwi_eth), ``hotel`` (biwi_hotel), ``univ`` (students001 +
students003) and ``zara1`` (crowds_zara01). Every other file in the folder is
always used for training.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: scene name -> file stems it is made of (leave-one-scene-out protocol).
SCENES: dict[str, tuple[str, ...]] = {
    "eth": ("biwi_eth",),
    "hotel": ("biwi_hotel",),
    "univ": ("students001", "students003"),
    "zara1": ("crowds_zara01",),
}

STEP_S = 0.4
"""Time between consecutive annotated frames [s]."""


class TrajectoryFormatError(ValueError):
    """A trajectory file is not in the four-column format, or holds too little."""


@dataclass(frozen=True)
class Track:
    """One scene file as a dense step grid.

    Attributes:
        name: file stem.
        positions: ``(F, P, 2)`` [m], NaN where pedestrian ``p`` is not annotated at step ``f``.
    """

    name: str
    positions: np.ndarray


def read_track_file(path: Path) -> Track:
    """Parse one four-column file.

    Raises:
        TrajectoryFormatError: unreadable file, wrong column count, non-numeric
            values, or fewer than two distinct frames.
    """
    try:
        text = path.read_text()
    except OSError as exc:
        raise TrajectoryFormatError(f"cannot read {path}: {exc}") from None
    rows = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        parts = line.split()
        if len(parts) != 4:
            raise TrajectoryFormatError(
                f"{path}:{lineno}: expected 4 columns (frame, pedestrian, x, y), got {len(parts)}"
            )
        try:
            rows.append([float(p) for p in parts])
        except ValueError:
            raise TrajectoryFormatError(f"{path}:{lineno}: non-numeric value in {line!r}") from None
    if not rows:
        raise TrajectoryFormatError(f"{path}: no rows")
    data = np.asarray(rows)
    if not np.all(np.isfinite(data)):
        raise TrajectoryFormatError(f"{path}: non-finite values")
    frames = np.unique(data[:, 0])
    if frames.size < 2:
        raise TrajectoryFormatError(f"{path}: needs at least two distinct frames")
    step = float(np.median(np.diff(frames)))
    frame_idx = np.rint((data[:, 0] - frames[0]) / step).astype(int)
    ped_ids, ped_idx = np.unique(data[:, 1], return_inverse=True)
    grid = np.full((frame_idx.max() + 1, ped_ids.size, 2), np.nan)
    grid[frame_idx, ped_idx] = data[:, 2:4]
    return Track(name=path.stem, positions=grid)


def windows_of(track: Track, length: int = 20) -> list[np.ndarray]:
    """All windows of ``length`` consecutive steps (stride 1), as SGAN builds them.

    Returns:
        list of ``(N, length, 2)`` [m] arrays, each with N >= 1 pedestrians
        present at every step of the window.
    """
    pos = track.positions
    present = ~np.isnan(pos[..., 0])  # (F, P)
    out = []
    for start in range(pos.shape[0] - length + 1):
        full = present[start : start + length].all(axis=0)
        if full.any():
            out.append(np.transpose(pos[start : start + length, full], (1, 0, 2)).copy())
    return out


def data_files(path: Path) -> list[Path]:
    """The ``*.txt`` files of a folder, or the file itself.

    Raises:
        TrajectoryFormatError: path missing, or a folder without ``*.txt`` files.
    """
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise TrajectoryFormatError(f"{path}: no such file or folder")
    files = sorted(p for p in path.glob("*.txt"))
    if not files:
        raise TrajectoryFormatError(f"{path}: no *.txt trajectory files")
    return files


def split_leave_out(files: Sequence[Path], leave_out: str | None) -> tuple[list[Path], list[Path]]:
    """Split files into (train, held-out) for one leave-one-scene-out run.

    Args:
        files: every trajectory file available.
        leave_out: a key of :data:`SCENES`, or None to train on everything.

    Raises:
        TrajectoryFormatError: unknown scene, or its files are not in ``files``.
    """
    if leave_out is None:
        return list(files), []
    key = leave_out.lower()
    if key not in SCENES:
        raise TrajectoryFormatError(
            f"unknown scene {leave_out!r}; valid scenes: {', '.join(SCENES)}"
        )
    stems = set(SCENES[key])
    held = [f for f in files if f.stem in stems]
    if {f.stem for f in held} != stems:
        raise TrajectoryFormatError(
            f"scene {key!r} needs files {sorted(stems)}; found {[f.name for f in held]}"
        )
    return [f for f in files if f.stem not in stems], held


def load_windows(files: Sequence[Path], length: int = 20) -> list[np.ndarray]:
    """Windows of every file, concatenated (see :func:`windows_of`)."""
    out: list[np.ndarray] = []
    for f in files:
        out.extend(windows_of(read_track_file(f), length))
    return out


def iter_batches(
    windows: Sequence[np.ndarray],
    max_humans: int,
    rng: np.random.Generator,
    rotate: bool = True,
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Shuffled, padded batches of windows with similar head counts.

    Windows are bucketed by their number of pedestrians (ties broken at
    random), cut into batches of at most ``max_humans`` pedestrians, and the
    batches are yielded in random order. With ``rotate`` each window is rotated
    by a uniform random angle about its centroid (data augmentation).

    Yields:
        ``(traj, mask)``: ``(B, N, L, 2)`` [m] positions padded with zeros, and
        ``(B, N)`` bool mask.
    """
    counts = np.array([w.shape[0] for w in windows])
    order = np.lexsort((rng.random(len(windows)), counts))
    batches: list[list[int]] = []
    current: list[int] = []
    for i in order:
        n_max = max([counts[j] for j in current] + [counts[i]])
        if current and n_max * (len(current) + 1) > max_humans:
            batches.append(current)
            current = []
        current.append(int(i))
    if current:
        batches.append(current)
    for b in rng.permutation(len(batches)):
        idx = batches[b]
        n = int(counts[idx].max())
        length = windows[idx[0]].shape[1]
        traj = np.zeros((len(idx), n, length, 2), dtype=np.float32)
        mask = np.zeros((len(idx), n), dtype=bool)
        for row, i in enumerate(idx):
            w = windows[i]
            if rotate:
                a = rng.uniform(0.0, 2.0 * np.pi)
                rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
                centre = w.reshape(-1, 2).mean(axis=0)
                w = (w - centre) @ rot.T + centre
            traj[row, : w.shape[0]] = w
            mask[row, : w.shape[0]] = True
        yield traj, mask

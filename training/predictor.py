"""``peekpass train-predictor`` and ``peekpass eval-predictor``.

Training and evaluation of the Social GAN predictor (Gupta et al., CVPR 2018)
and of the residual mixture (``--model resmix``, :mod:`planner.prediction.resmix`)
on ETH/UCY-format trajectory files (leave-one-scene-out), and its comparison
with the constant-velocity predictor CVM-S (Schöller et al., RA-L 2020) in the
same run. Bad input (missing files, wrong format, too-short tracks, unreadable
weights) becomes :class:`app.cli.UsageError` (exit code 2).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import shlex
import sys
from pathlib import Path
from typing import Any

import torch

from experiments.errors import UsageError
from planner.prediction import resmix, sgan
from planner.prediction.cv import ConstantVelocityPredictor
from training.metrics import evaluate, format_table
from training.resmix_training import ResmixTrainConfig, train_resmix
from training.sgan_training import TrainConfig, train_sgan
from training.trajectories import (
    SCENES,
    TrajectoryFormatError,
    data_files,
    load_windows,
    read_track_file,
    split_leave_out,
    windows_of,
)

DEFAULT_EPOCHS = 20
"""Epochs when ``--epochs`` is not given."""


def _pick_device(requested: str | None) -> str:
    if requested:
        return requested
    return "cuda" if torch.cuda.is_available() else "cpu"


def _meta(args: argparse.Namespace, scene: str, train_files: list[Path], device: str, report: Any) -> dict[str, Any]:
    return {
        "command": "peekpass " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
        "leave_out": scene,
        "train_files": [f.name for f in train_files],
        "seed": args.seed,
        "device": device,
        "torch": str(torch.__version__),
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "report": vars(report),
    }


def cli_train(args: argparse.Namespace) -> int:
    """Train ``--model`` on every file of ``--data`` except the ``--leave-out`` scene."""
    if getattr(args, "model", "sgan") == "resmix":
        return _train_resmix(args)
    device = _pick_device(args.device)
    if device == "cpu":
        torch.set_num_threads(1)
    try:
        files = data_files(Path(args.data))
        train_files, held = split_leave_out(files, args.leave_out)
        windows = load_windows(train_files)
    except TrajectoryFormatError as exc:
        raise UsageError(str(exc)) from None
    if not windows:
        raise UsageError(
            f"no 20-step windows in {args.data}: every track is shorter than 8 + 12 steps"
        )
    cfg = TrainConfig(epochs=args.epochs or DEFAULT_EPOCHS, seed=args.seed)
    scene = args.leave_out.lower() if args.leave_out else "none"
    out = Path(args.out or f"sgan_{scene}.pt")
    print(
        f"training on {len(train_files)} files ({len(windows)} windows), "
        f"held out: {scene} ({', '.join(f.name for f in held) or '-'}), device {device}",
        file=sys.stderr,
    )
    gen, report = train_sgan(windows, cfg, device=device)
    sgan.save_weights(out, gen, _meta(args, scene, train_files, device, report))
    print(
        f"wrote {out}: {report.steps} steps in {report.wall_s:.0f} s, "
        f"final variety loss {report.final_variety_m:.3f} m",
        file=sys.stderr,
    )
    return 0


def _train_resmix(args: argparse.Namespace) -> int:
    """Train the residual mixture (CPU, one thread; early stopping on a validation split)."""
    torch.set_num_threads(1)
    try:
        files = data_files(Path(args.data))
        train_files, held = split_leave_out(files, args.leave_out)
        per_file = [windows_of(read_track_file(f)) for f in train_files]
    except TrajectoryFormatError as exc:
        raise UsageError(str(exc)) from None
    if not any(per_file):
        raise UsageError(f"no 20-step windows in {args.data}: every track is shorter than 8 + 12 steps")
    cfg = ResmixTrainConfig(max_epochs=args.epochs or ResmixTrainConfig.max_epochs, seed=args.seed)
    scene = args.leave_out.lower() if args.leave_out else "none"
    out = Path(args.out or f"resmix_{scene}.npz")
    print(
        f"training resmix on {len(train_files)} files, held out: {scene} "
        f"({', '.join(f.name for f in held) or '-'}), cpu",
        file=sys.stderr,
    )
    try:
        net, report = train_resmix(per_file, cfg)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    resmix.save_weights(out, net.cfg, net.layer_arrays(), _meta(args, scene, train_files, "cpu", report))
    print(
        f"wrote {out}: {report.epochs} epochs (best {report.best_epoch}) in {report.wall_s:.0f} s, "
        f"validation NLL {report.best_val_nll:.2f}",
        file=sys.stderr,
    )
    return 0


def cli_eval(args: argparse.Namespace) -> int:
    """minADE/minFDE and KDE NLL of ``--predictor`` and of CVM-S on ``--data``."""
    torch.set_num_threads(1)
    try:
        files = data_files(Path(args.data))
        windows = load_windows(files)
    except TrajectoryFormatError as exc:
        raise UsageError(str(exc)) from None
    if not windows:
        raise UsageError(f"no 20-step windows in {args.data}: every track is shorter than 8 + 12 steps")
    if args.samples < 1:
        raise UsageError("--samples must be >= 1")
    predictors = [_make(args.predictor, args.weights)]
    if args.predictor != "cv":
        predictors.append(_make("cv", None))
    results = [evaluate(p, windows, samples=args.samples, seed=0) for p in predictors]
    payload = {
        "data": [f.name for f in files],
        "scenes": [k for k, stems in SCENES.items() if {f.stem for f in files} >= set(stems)],
        "samples": args.samples,
        "results": [r.to_dict() for r in results],
    }
    if args.json:
        print(json.dumps(payload, indent=2))
    else:
        print(format_table(results))
    return 0


def _make(name: str, weights: str | None) -> Any:
    if name == "cv":
        return ConstantVelocityPredictor()
    if name == "resmix":
        try:
            return resmix.load_default_predictor(weights)
        except resmix.WeightsError as exc:
            raise UsageError(str(exc)) from None
    try:
        return sgan.load_default_predictor(weights)
    except sgan.WeightsError as exc:
        raise UsageError(str(exc)) from None

"""Fuse a whole sequence and write its results: the engine behind `vkfusion run` and `demo`."""
from __future__ import annotations

import json
import logging
import os
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np

from .config import FusionConfig
from .errors import DataError
from .io.files import atomic_output, output_folder
from .loaders.base import DataLoader
from .loaders.prefetch import prefetch
from .progress import Progress
from .checks import DepthStats, run_warnings

log = logging.getLogger("vkfusion.run")
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@dataclass
class RunResult:
    """What a run produced: output paths and the summary written to summary.json."""

    out_dir: Path
    mesh_path: Path
    trajectory_path: Path
    summary_path: Path
    summary: dict[str, Any] = field(default_factory=dict)
    fusion: Any = None  # the KinectFusion object when keep_fusion=True


class StopOnSignal:
    """Inside the block the first SIGINT or SIGTERM only sets `requested` (the signal's name), so the
    loop can finish its frame and write what it has; the handlers are then restored, so a second
    signal stops the process as usual. Outside the main thread signals cannot be caught: no-op."""

    def __enter__(self) -> "StopOnSignal":
        self.requested: Optional[str] = None
        self._previous: dict = {}
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in STOP_SIGNALS}
        return self

    def _handle(self, signum: int, _frame) -> None:
        self.requested = signal.Signals(signum).name
        log.warning("%s: finishing the current frame, then writing what was fused (again to abort)", self.requested)
        self._restore()

    def _restore(self) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}

    def __exit__(self, *exc) -> None:
        self._restore()


def stage_means(per_frame: list[dict[str, float]]) -> dict[str, float]:
    """Mean ms of each stage over the frames that ran it (the first frame has no ICP)."""
    keys = sorted({k for d in per_frame for k in d})
    return {k: float(np.mean([d[k] for d in per_frame if k in d])) for k in keys}


def accuracy(ground_truth, stamps: list[float], poses: list[np.ndarray]) -> dict:
    """ATE/RPE of the estimate against the data set's ground-truth trajectory, computed as
    `vkfusion eval --gt DATA trajectory.txt` does (same association, alignment and RPE step)."""
    from .eval.metrics import ate, rpe

    if ground_truth is None:
        return {}
    est = (np.asarray(stamps), np.asarray(poses))
    try:
        out: dict[str, Any] = {"ate": ate(ground_truth, est)}
    except DataError as exc:
        return {"ate": None, "ate_error": str(exc)}
    out["ate_rmse_m"] = out["ate"]["rmse"]
    try:
        out["rpe"] = rpe(ground_truth, est, 1.0)
    except (ValueError, DataError) as exc:
        out["rpe"] = None
        out["rpe_error"] = str(exc)
    return out


def describe_data(loader: DataLoader) -> dict[str, Any]:
    """What was read: data path, detected format, intrinsics (and where from), depth scale."""
    k = loader.intrinsics
    return {
        "data": loader.source,
        "format": loader.format_name,
        "intrinsics": {"width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
                       "source": loader.intrinsics_source},
        "depth_scale": loader.depth_scale,
    }


def write_json(path: Path, data: dict) -> None:
    text = json.dumps(data, indent=2, default=float)
    with atomic_output(path) as tmp:
        tmp.write_text(text)


def run_sequence(loader: DataLoader, config: FusionConfig, out_dir: os.PathLike | str, *,
                 device: Optional[str] = None, progress: bool = True, keep_fusion: bool = False) -> RunResult:
    """Fuse every frame of `loader` with `config`; write mesh.ply, trajectory.txt, summary.json.

    The trajectory is camera-to-world in TUM format with world = the first camera; frames whose
    tracking was lost keep the last good pose. Ground truth, where the loader has it, is
    evaluated with ATE (SE(3)-aligned) and RPE over 1 s. A SIGINT or SIGTERM during the frames
    stops after the current one; what was fused is written with summary["interrupted"] true.
    Every file is written under a temporary name and renamed. Checks that name the likely cause
    of a bad result go to summary["warnings"] and, one line each, to the log (stderr).
    """
    from . import engine
    from .fusion import KinectFusion
    from .io.mesh import save_mesh
    from .io.trajectory import write_tum

    out = output_folder(out_dir)
    fusion = KinectFusion(loader.intrinsics, config=config, device=device)
    try:
        total = len(loader)
    except TypeError:
        total = None
    bar = Progress(total) if progress else None
    stamps, poses, stage_ms, lost_frames, relocalised = [], [], [], [], []
    depth = DepthStats(config.depth_min_m, config.depth_max_m, loader.intrinsics)
    start = time.perf_counter()
    with StopOnSignal() as stop:
        for frame in prefetch(loader):
            result = fusion.process(frame)
            stamps.append(frame.timestamp_s)
            poses.append(result.T_world_cam)
            stage_ms.append(result.stage_ms)
            depth.add(frame)
            if not result.tracked:
                lost_frames.append({"index": frame.index, "timestamp_s": frame.timestamp_s, "reason": result.reason})
            if result.state == "relocalised":
                relocalised.append({"index": frame.index, "timestamp_s": frame.timestamp_s})
            if bar:
                bar.update(result.state, len(lost_frames))
            if stop.requested:
                break
    elapsed = time.perf_counter() - start
    if bar:
        bar.close()
    if not poses:
        raise ValueError("the sequence yielded no frames")

    mesh_path, traj_path, summary_path = out / "mesh.ply", out / "trajectory.txt", out / "summary.json"
    mesh = fusion.extract_mesh()
    save_mesh(mesh, mesh_path)
    write_tum(traj_path, stamps, np.asarray(poses))
    warnings = run_warnings(depth, loader.depth_scale, lost_frames, len(poses), mesh, fusion.volume)
    summary: dict[str, Any] = {
        **describe_data(loader),
        "frames": len(poses),
        "tracked": len(poses) - len(lost_frames),
        "lost": len(lost_frames),
        "lost_frames": lost_frames,
        "relocalised_frames": relocalised,
        "keyframes": None if fusion.keyframes is None else len(fusion.keyframes),
        "skipped": len(loader.skipped),
        "skipped_frames": [{"index": i, "problem": p} for i, p in loader.skipped],
        "interrupted": stop.requested is not None,
        "warnings": warnings,
        "fps": len(poses) / elapsed if elapsed > 0 else 0.0,
        "wall_s": elapsed,
        "stage_ms": stage_means(stage_ms),
        "device": fusion.device_name,
        "config": config.to_dict(),
        "color_frames": fusion.color_frames,
        **fusion.volume.summary(),
        "validation_messages": len(engine.validation_messages()) if fusion.context.validation else None,
    }
    summary.update(accuracy(loader.ground_truth(), stamps, poses))
    for warning in warnings:
        log.warning("warning: %s", warning)
    write_json(summary_path, summary)
    return RunResult(out, mesh_path, traj_path, summary_path, summary, fusion if keep_fusion else None)

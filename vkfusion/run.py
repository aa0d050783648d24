"""Fuse a whole sequence and write its results: the engine behind `vkfusion run` and `demo`."""
from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

from .config import FusionConfig
from .errors import DataError, error_line
from .io.files import atomic_output, output_folder
from .loaders.base import DataLoader
from .loaders.prefetch import prefetch
from .progress import Progress
from .checks import DepthStats, run_warnings

log = logging.getLogger("vkfusion.run")
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
OUTPUTS = ("trajectory.txt", "summary.json", "mesh.ply")  # in the order written: small ones first
# Why an output step can fail: the file system (a full disk), host memory, a device limit (the native
# module's ValueError: a mesh over maxStorageBufferRange; RuntimeError: VulkanError), bad data (DataError).
OUTPUT_FAULTS = (OSError, MemoryError, ValueError, RuntimeError)


@dataclass
class RunResult:
    """What a run produced: output paths and the summary written to summary.json."""

    out_dir: Path
    mesh_path: Path
    trajectory_path: Path
    summary_path: Path
    summary: dict[str, Any] = field(default_factory=dict)
    fusion: Any = None  # the KinectFusion object when keep_fusion=True
    outputs: dict[str, str] = field(default_factory=dict)  # file name -> "written" or "failed: <cause>"

    @property
    def failed_outputs(self) -> list[str]:
        """One line per file that could not be written: "<file name>: not written: <cause>"."""
        return failed_lines(self.outputs)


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


def write_mesh(fusion, path: Path) -> int:
    """Write the fused surface to `path` as binary PLY (atomically); return its vertex count.
    Streamed in chunks by `fusion.export_mesh` where there is one, else extracted whole and saved."""
    from .io.mesh import ply_vertex_count, save_mesh

    if hasattr(fusion, "export_mesh"):
        fusion.export_mesh(path)
    else:
        save_mesh(fusion.extract_mesh(), path)
    return ply_vertex_count(path)


def failure_cause(exc: BaseException) -> str:
    """One line for why an output step failed (an OSError names its path)."""
    line = error_line(exc)
    if isinstance(exc, MemoryError):
        return f"out of host memory: {line}" if line else "out of host memory"
    return line or type(exc).__name__


def guarded(outputs: dict[str, str], path: Path, write: Callable[[Path], Any]) -> Any:
    """`write(path)`'s result, outputs[path.name] = "written"; when it fails with one of
    OUTPUT_FAULTS: None, outputs[path.name] = "failed: <cause>" (atomic_output left no file)."""
    try:
        result = write(path)
    except OUTPUT_FAULTS as exc:
        outputs[path.name] = f"failed: {failure_cause(exc)}"
        return None
    outputs[path.name] = "written"
    return result


def failed_lines(outputs: dict[str, str]) -> list[str]:
    """"<file name>: not written: <cause>" for each failed output."""
    return [f"{name}: not written: {status.removeprefix('failed: ')}" for name, status in outputs.items()
            if status.startswith("failed: ")]


def run_sequence(loader: DataLoader, config: FusionConfig, out_dir: os.PathLike | str, *,
                 device: Optional[str] = None, progress: bool = True, keep_fusion: bool = False,
                 load_map: Optional[os.PathLike | str] = None,
                 save_map: Optional[os.PathLike | str] = None) -> RunResult:
    """Fuse every frame of `loader` with `config`; write trajectory.txt, summary.json, mesh.ply.

    load_map: a map file written by KinectFusion.save_map (`--save-map`) to go on from (its map,
    last pose and motion; config's voxel size, truncation and weight cap must match it).
    save_map: where to write the whole map at the end (after mesh.ply, a guarded step as the
    others: its status is summary["outputs"][file name]).

    The trajectory is camera-to-world in TUM format with world = the first camera; frames whose
    tracking was lost keep the last good pose. Ground truth, where the loader has it, is
    evaluated with ATE (SE(3)-aligned) and RPE over 1 s. A SIGINT or SIGTERM during the frames
    stops after the current one; what was fused is written with summary["interrupted"] true.
    Checks that name the likely cause of a bad result go to summary["warnings"] and, one line
    each, to the log (stderr).

    Outputs, small ones first: trajectory.txt; summary.json with what is known before the mesh
    (its "outputs" say "mesh.ply": "pending"; it stays if the process dies later, or if the
    final rewrite fails, as that failure's line says); mesh.ply; summary.json again, final.
    Files of an earlier run in `out_dir` under these names are removed first. Each file is
    written under a temporary name and renamed. A step that fails with one of OUTPUT_FAULTS
    (a full disk, host memory, a mesh over the device's buffer limit) leaves no file, not even
    a temporary one, and the next step still runs: the final summary's "outputs"
    ({"trajectory.txt" | "mesh.ply": "written" | "failed: <cause>"}) and "warnings"
    ("<file name>: not written: <cause>") say so, and RunResult.failed_outputs lists every
    failure, that of the final summary.json included. Nothing is raised for them.
    """
    from . import engine
    from .fusion import KinectFusion
    from .io.trajectory import write_tum

    out = output_folder(out_dir)
    fusion = KinectFusion(loader.intrinsics, config=config, device=device)
    if load_map is not None:
        fusion.load_map(load_map)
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

    traj_path, summary_path, mesh_path = (out / name for name in OUTPUTS)
    for path in (traj_path, summary_path, mesh_path):
        with contextlib.suppress(OSError):  # an earlier run's; one that cannot go fails its step below
            path.unlink(missing_ok=True)
    outputs = dict.fromkeys(OUTPUTS, "pending")
    guarded(outputs, traj_path, lambda p: write_tum(p, stamps, np.asarray(poses)))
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
        "warnings": [],  # these two: by write_summary
        "outputs": {},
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

    def write_summary(checks: list[str]) -> None:
        others = {name: status for name, status in outputs.items() if name != summary_path.name}
        summary.update(warnings=checks + failed_lines(others), outputs=others)
        guarded(outputs, summary_path, lambda p: write_json(p, summary))

    write_summary(run_warnings(depth, loader.depth_scale, lost_frames, len(poses), None, fusion.volume))
    first_summary = outputs[summary_path.name]
    mesh_vertices = guarded(outputs, mesh_path, lambda p: write_mesh(fusion, p))
    if save_map is not None:
        outputs[Path(save_map).name] = "pending"
        guarded(outputs, Path(save_map), fusion.save_map)
    summary.update({k: v for k, v in fusion.volume.summary().items() if k.startswith(("map_", "swap"))})
    checks = run_warnings(depth, loader.depth_scale, lost_frames, len(poses), mesh_vertices, fusion.volume)
    for warning in checks:
        log.warning("warning: %s", warning)
    write_summary(checks)
    if first_summary == "written" and outputs[summary_path.name] != "written":
        outputs[summary_path.name] += f"; the one written before {mesh_path.name} is kept"
    return RunResult(out, mesh_path, traj_path, summary_path, summary, fusion if keep_fusion else None, outputs)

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
from .io.files import atomic_output, clear_earlier_outputs, output_folder, record_output
from .io.mesh import MESH_FORMATS
from .loaders.base import DataLoader
from .loaders.prefetch import prefetch
from .progress import Progress
from .checks import DepthStats, RunEvidence, frame_step, run_warnings

log = logging.getLogger("vkfusion.run")
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
OUTPUTS = ("trajectory.txt", "summary.json", "mesh.ply")  # in the order written: small ones first
OTHER_OUTPUTS = tuple(f"mesh.{f}" for f in MESH_FORMATS[1:]) + ("points.ply", "render.png")
# Why an output step can fail: the file system (a full disk), host memory, a device limit (the native
# module's ValueError: a mesh over maxStorageBufferRange; RuntimeError: VulkanError), bad data (DataError).
OUTPUT_FAULTS = (OSError, MemoryError, ValueError, RuntimeError)
POOR_LOST_FRACTION = 0.5  # a finished run that lost more than this share of its frames is a poor result


@dataclass
class OutputChoices:
    """What a run writes beside trajectory.txt and summary.json.

    mesh_format: "ply" (binary, streamed chunk by chunk: any size), "obj" or "glb" (the mesh whole
    in host memory), or None for no mesh. point_cloud: also points.ply, the surface points (the
    mesh's vertices) with normals and colour, no faces. picture: also render.png, the map rendered
    from above and behind the first camera. frame_log: a CSV file with one row per frame (state,
    reason, ICP health, ms per stage), or None.
    """

    mesh_format: Optional[str] = "ply"
    point_cloud: bool = False
    picture: bool = True
    frame_log: Optional[os.PathLike | str] = None

    def __post_init__(self) -> None:
        if self.mesh_format is not None and self.mesh_format not in MESH_FORMATS:
            raise ValueError(f"mesh format must be one of {', '.join(MESH_FORMATS)} or None, got {self.mesh_format!r}")


@dataclass
class RunResult:
    """What a run produced: output paths and the summary written to summary.json."""

    out_dir: Path
    mesh_path: Optional[Path]  # None when no mesh was asked for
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
    """Write the fused surface to `path` (atomically; format by extension, vkfusion.io.mesh);
    return its vertex count. A .ply is streamed in chunks by `fusion.export_mesh` where there is
    one; otherwise the mesh is extracted whole and saved."""
    from .io.mesh import ply_vertex_count, save_mesh

    if path.suffix == ".ply" and hasattr(fusion, "export_mesh"):
        fusion.export_mesh(path)
        return ply_vertex_count(path)
    mesh = fusion.extract_mesh()
    save_mesh(mesh, path)
    return len(mesh.vertices)


def write_points(fusion, path: Path) -> int:
    """Write the surface points (the mesh's vertices) with normals and colour as a binary PLY
    point cloud (atomically); return their count."""
    from .io.mesh import save_point_cloud

    mesh = fusion.extract_mesh()
    colors = mesh.visual.vertex_colors[:, :3] if mesh.visual.kind == "vertex" else None
    save_point_cloud(path, np.asarray(mesh.vertices), np.asarray(mesh.vertex_normals), colors)
    return len(mesh.vertices)


def write_picture(fusion, path: Path, width: int = 800, height: int = 600, mesh_path: Optional[Path] = None) -> Path:
    """A picture of the map seen from above and behind the first camera (world = first camera,
    y down), framing every observed voxel; colour where the map has it, else shaded. A map with
    blocks in host memory (streaming) is drawn from the mesh written at mesh_path, which holds
    them all (`io.picture.splat_picture`); the map's own raycast sees only the device's blocks."""
    from PIL import Image

    bounds = fusion.volume.bounds_m()
    if bounds is None:
        raise ValueError("the map is empty: no picture to render")
    lo, hi = bounds
    centre, radius = (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 0.5)
    direction = np.array([0.0, -0.6, -1.0]) / np.linalg.norm([0.0, -0.6, -1.0])  # behind (-z) and above (-y)
    eye = centre + 1.15 * radius * direction
    view = dict(up=(0.0, -1.0, 0.0), fov_y_deg=60.0, width=width, height=height, near_m=0.05, far_m=4.0 * radius + 1.0)
    if fusion.volume.host_blocks and mesh_path is not None and mesh_path.is_file():
        image = _mesh_picture(mesh_path, eye, centre, view)
    else:
        mode = "color" if fusion.volume.has_color and fusion.color_frames else "shaded"
        image, _ = fusion.volume.render(eye, centre, mode=mode, **view)
    with atomic_output(path) as tmp:
        Image.fromarray(image).save(tmp, format="PNG")
    return path


def _mesh_picture(mesh_path: Path, eye: np.ndarray, centre: np.ndarray, view: dict) -> np.ndarray:
    """The written mesh's vertices splatted from eye towards centre (vertex colours where it has them)."""
    import trimesh

    from .io.picture import splat_picture

    mesh = trimesh.load(mesh_path, process=False, force="mesh")
    colors = mesh.visual.vertex_colors[:, :3] if mesh.visual.kind == "vertex" else None
    normals = None if colors is not None else mesh.vertex_normals
    return splat_picture(mesh.vertices, normals, colors, eye, centre, **view)


FRAME_LOG_FIELDS = ("index", "timestamp_s", "state", "reason", "inliers", "inlier_ratio", "rms_residual_m",
                    "condition_number", "weak_directions", "icp_iterations", "photometric_pixels",
                    "feature_matches", "feature_inliers", "feature_disagreement_m", "feature_disagreement_deg",
                    "icp_starts", "doubt")


def write_frame_log(path: Path, rows: list[dict[str, Any]]) -> None:
    """CSV of one row per frame: FRAME_LOG_FIELDS, then `ms_<stage>` for every stage any frame
    ran (empty where a frame did not run it)."""
    import csv

    stages = sorted({k for r in rows for k in r["stage_ms"]})
    with atomic_output(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow([*FRAME_LOG_FIELDS, *(f"ms_{s}" for s in stages)])
        for r in rows:
            writer.writerow([*("" if r[k] is None else r[k] for k in FRAME_LOG_FIELDS),
                             *(f"{r['stage_ms'][s]:.3f}" if s in r["stage_ms"] else "" for s in stages)])


def frame_row(result) -> dict[str, Any]:
    """A frame log row of a TrackingResult."""
    return {"index": result.frame_index, "timestamp_s": result.timestamp_s, "state": result.state,
            "reason": result.reason, "inliers": result.inliers, "inlier_ratio": result.inlier_ratio,
            "rms_residual_m": result.rms_residual_m, "condition_number": result.condition_number,
            "weak_directions": len(result.weak_directions), "icp_iterations": result.icp_iterations,
            "photometric_pixels": result.photometric_pixels, "feature_matches": result.feature_matches,
            "feature_inliers": result.feature_inliers, "feature_disagreement_m": result.feature_disagreement_m,
            "feature_disagreement_deg": result.feature_disagreement_deg, "icp_starts": result.icp_starts,
            "doubt": result.doubt,
            "stage_ms": {k: float(v) for k, v in (result.stage_ms or {}).items() if isinstance(v, (int, float))}}


def uncertain_entry(result) -> dict[str, Any]:
    """summary.json's record of a frame whose first ICP result was not taken as it was: why (its
    doubt), what became of it (state, ICP starts) and its feature figures."""
    return {"index": result.frame_index, "timestamp_s": result.timestamp_s, "doubt": result.doubt,
            "state": result.state, "icp_starts": result.icp_starts, "feature_inliers": result.feature_inliers,
            "feature_disagreement_m": None if np.isnan(result.feature_disagreement_m)
            else round(result.feature_disagreement_m, 4),
            "feature_disagreement_deg": None if np.isnan(result.feature_disagreement_deg)
            else round(result.feature_disagreement_deg, 3)}


def degenerate_entry(result) -> dict[str, Any]:
    """summary.json's record of a frame tracked with directions the geometry left unconstrained:
    its index, time and weak directions (TrackingResult.weak_directions, 4 decimals)."""
    return {"index": result.frame_index, "timestamp_s": result.timestamp_s,
            "weak_directions": np.round(result.weak_directions, 4).tolist()}


def failure_cause(exc: BaseException) -> str:
    """One line for why an output step failed (an OSError names its path)."""
    line = error_line(exc)
    if isinstance(exc, MemoryError):
        return f"out of host memory: {line}" if line else "out of host memory"
    return line or type(exc).__name__


def guarded(outputs: dict[str, str], path: Path, write: Callable[[Path], Any], record: bool = True) -> Any:
    """`write(path)`'s result, outputs[path.name] = "written"; when it fails with one of
    OUTPUT_FAULTS: None, outputs[path.name] = "failed: <cause>" (atomic_output left no file).
    record: note the file in its folder's manifest, so that the next run there replaces it
    (io.files.clear_earlier_outputs); a saved map is not noted, a later run must not remove it."""
    try:
        result = write(path)
    except OUTPUT_FAULTS as exc:
        outputs[path.name] = f"failed: {failure_cause(exc)}"
        return None
    outputs[path.name] = "written"
    if record:
        with contextlib.suppress(OSError):
            record_output(path)
    return result


def failed_lines(outputs: dict[str, str]) -> list[str]:
    """"<file name>: not written: <cause>" for each failed output."""
    return [f"{name}: not written: {status.removeprefix('failed: ')}" for name, status in outputs.items()
            if status.startswith("failed: ")]


def poor_result(frames: int, lost: int, mesh_vertices: Optional[int]) -> list[str]:
    """Why a finished run's result is not usable (empty: it is): most frames lost, an empty mesh."""
    why = []
    if frames and lost > POOR_LOST_FRACTION * frames:
        why.append(f"{lost} of {frames} frames lost")
    if mesh_vertices == 0:
        why.append("the mesh is empty")
    return why


class KnownPoses:
    """Camera-to-world poses to fuse frames at instead of tracking them: "gt" (each frame's
    ground truth) or a trajectory file (any vkfusion.io.trajectory format; a frame takes the pose
    stamped within max_difference_s of it, as `eval` associates). ValueError for "gt" on data
    without ground truth."""

    def __init__(self, source: os.PathLike | str, loader: DataLoader, max_difference_s: float = 0.02) -> None:
        from .io.trajectory import read_trajectory

        self.source = os.fspath(source)
        self.max_difference_s = max_difference_s
        self._stamps = self._poses = None
        if self.source == "gt":
            if loader.ground_truth() is None:
                raise ValueError(f"--poses gt: {loader.source} has no ground truth; give a trajectory file")
        else:
            stamps, poses = read_trajectory(source)
            order = np.argsort(stamps)
            self._stamps, self._poses = np.asarray(stamps)[order], np.asarray(poses)[order]

    def pose_for(self, frame) -> Optional[np.ndarray]:
        """The (4, 4) pose of `frame`, or None when none is known."""
        if self._stamps is None:
            return frame.T_world_cam_gt
        i = int(np.searchsorted(self._stamps, frame.timestamp_s))
        near = [j for j in (i - 1, i) if 0 <= j < len(self._stamps)]
        j = min(near, key=lambda j: abs(self._stamps[j] - frame.timestamp_s), default=None)
        if j is None or abs(self._stamps[j] - frame.timestamp_s) > self.max_difference_s:
            return None
        return self._poses[j]


def run_sequence(loader: DataLoader, config: FusionConfig, out_dir: os.PathLike | str, *,
                 device: Optional[str] = None, progress: bool = True, keep_fusion: bool = False,
                 load_map: Optional[os.PathLike | str] = None,
                 save_map: Optional[os.PathLike | str] = None, all_poses: bool = False,
                 known_poses: Optional[os.PathLike | str] = None,
                 choices: OutputChoices = OutputChoices()) -> RunResult:
    """Fuse every frame of `loader` with `config`; write trajectory.txt, summary.json, mesh.ply.

    known_poses: "gt" or a trajectory file (KnownPoses): fuse each frame at its known pose, no tracking
    (the trajectory is then in that pose's world; a frame without one is lost). choices: the
    outputs beside trajectory and summary (OutputChoices: mesh format or none, point cloud,
    picture, frame log), each a guarded step as the mesh.

    load_map: a map file written by KinectFusion.save_map (`--save-map`) to go on from (its map,
    last pose and motion; config's voxel size, truncation and weight cap must match it).
    save_map: where to write the whole map at the end (after mesh.ply, a guarded step as the
    others: its status is summary["outputs"][file name]).

    The trajectory is camera-to-world in TUM format with world = the first camera, of the frames
    that were tracked (lost ones are in summary["lost_frames"]); all_poses: every frame, a lost
    one with the last good pose. Ground truth, where the loader has it, is evaluated over the
    written trajectory (summary["ate_frames"] of summary["frames"]) with ATE (SE(3)-aligned) and
    RPE over 1 s. A SIGINT or SIGTERM during the frames stops after the current one; what was
    fused is written with summary["interrupted"] true and summary["interrupted_by"] the signal's
    name. With the loader's on_bad_frame="stop", an unreadable frame after the first stops the
    frames the same way (summary["stopped_at_bad_frame"]: the problem). summary["poor_result"]
    lists why a finished run's result is not usable (`poor_result`; empty when it is).
    Checks that name the likely cause of a bad result go to summary["warnings"] and, one line
    each, to the log (stderr).

    Outputs, small ones first: trajectory.txt; summary.json with what is known before the mesh
    (its "outputs" say "mesh.ply": "pending"; it stays if the process dies later, or if the
    final rewrite fails, as that failure's line says); mesh.ply; summary.json again, final.
    Files an earlier vkfusion command wrote into `out_dir` (these names, and those its manifest
    lists, io.files.clear_earlier_outputs: a demo's render.png, say) are removed first. Each file is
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
    known = KnownPoses(known_poses, loader) if known_poses is not None else None
    fusion = KinectFusion(loader.intrinsics, config=config, device=device)
    if load_map is not None:
        fusion.load_map(load_map)
    try:
        total = len(loader)
    except TypeError:
        total = None
    bar = Progress(total) if progress else None
    if bar:
        fusion.on_refuse = bar.refusing
    stamps, poses, tracked, truth, stage_ms, lost_frames, relocalised, rows = [], [], [], [], [], [], [], []
    degenerate, uncertain, no_pose, photometric, feature_frames = [], [], [], 0, 0
    box = fusion.volume.bounds_m() if fusion.volume.kind == "dense" else None
    depth = DepthStats(config.depth_min_m, config.depth_max_m, loader.intrinsics, box)
    bad_frame: Optional[str] = None
    T_gt_prev = None
    start = time.perf_counter()
    with StopOnSignal() as stop:
        try:
            for frame in prefetch(loader):
                T_known = known.pose_for(frame) if known else None
                if known and T_known is None:  # nothing to fuse it at: skipped, not lost
                    no_pose.append({"index": frame.index, "problem": f"no pose in {known.source} for this frame"})
                    continue
                result = fusion.process(frame, T_known) if known else fusion.process(frame)
                stamps.append(frame.timestamp_s)
                poses.append(result.T_world_cam)
                tracked.append(result.tracked)
                truth.append(frame.T_world_cam_gt)
                stage_ms.append(result.stage_ms)
                if choices.frame_log is not None:
                    rows.append(frame_row(result))
                depth.add(frame, result.T_world_cam if result.tracked else None)
                if not result.tracked:
                    lost = {"index": frame.index, "timestamp_s": frame.timestamp_s, "reason": result.reason}
                    step = frame_step(T_gt_prev, frame.T_world_cam_gt)
                    if step is not None:
                        lost["gt_step_deg"], lost["gt_step_m"] = step
                    lost_frames.append(lost)
                T_gt_prev = frame.T_world_cam_gt
                if result.state == "relocalised":
                    relocalised.append({"index": frame.index, "timestamp_s": frame.timestamp_s})
                if result.state == "degenerate":
                    degenerate.append(degenerate_entry(result))
                if result.doubt is not None:
                    uncertain.append(uncertain_entry(result))
                photometric += int(result.photometric_pixels > 0)
                feature_frames += int(result.feature_inliers > 0)
                if "refuse" in result.stage_ms:
                    loop = fusion.loops_closed[-1]
                    log.warning("closed a loop at frame %d (the camera moved %.2f m, %.1f deg): re-fused %d frames "
                                "in %.1f s", loop.frame_index, loop.correction_m, loop.correction_deg,
                                loop.refused_frames, loop.refuse_ms / 1000.0)
                if bar:
                    bar.update(result.state, len(lost_frames))
                if stop.requested:
                    break
        except DataError as exc:  # on_bad_frame="stop": what was fused is still written
            if not poses:
                raise
            bad_frame = error_line(exc)
            log.warning("stopped at an unreadable frame (--on-bad-frame stop): %s; writing what %s fused",
                        bad_frame, "the first frame" if len(poses) == 1 else f"{len(poses)} frames")
    elapsed = time.perf_counter() - start
    if bar:
        bar.close()
    if not poses and no_pose:
        raise DataError(known.source, f"none of the {len(no_pose)} frames has a pose stamped within "
                                      f"{known.max_difference_s} s of it")
    if not poses:
        raise ValueError("the sequence yielded no frames")
    if fusion.loops_closed:  # loop closure moved the frames fused before it
        poses = [T for _, T in fusion.trajectory]

    traj_path, summary_path = out / OUTPUTS[0], out / OUTPUTS[1]
    mesh_path = out / f"mesh.{choices.mesh_format}" if choices.mesh_format else None
    clear_earlier_outputs(out, OUTPUTS + OTHER_OUTPUTS)  # an earlier run's; one that cannot go fails its step
    later = [p for p in (mesh_path, out / "points.ply" if choices.point_cloud else None,
                         out / "render.png" if choices.picture else None) if p is not None]
    outputs = dict.fromkeys([traj_path.name, summary_path.name, *(p.name for p in later)], "pending")
    keep = [i for i, ok in enumerate(tracked) if ok or all_poses]
    kept_stamps, kept_poses = [stamps[i] for i in keep], [poses[i] for i in keep]
    guarded(outputs, traj_path, lambda p: write_tum(p, kept_stamps, np.asarray(kept_poses).reshape(-1, 4, 4)))
    summary: dict[str, Any] = {
        **describe_data(loader),
        "frames": len(poses),
        "tracked": len(poses) - len(lost_frames),
        "lost": len(lost_frames),
        "lost_frames": lost_frames,
        "relocalised_frames": relocalised,
        "degenerate": len(degenerate),
        "degenerate_frames": degenerate,
        "photometric_frames": photometric,
        "feature_frames": feature_frames,
        "uncertain": len(uncertain),
        "uncertain_frames": uncertain,
        "loops_closed": [loop.as_dict() for loop in fusion.loops_closed],
        "loop_closure_store_mb": (None if fusion.loop_closure is None
                                  else round(fusion.loop_closure.store.nbytes / 2**20, 1)),
        "keyframes": None if fusion.keyframes is None else len(fusion.keyframes),
        "skipped": len(loader.skipped) + len(no_pose),
        "skipped_frames": sorted([{"index": i, "problem": p} for i, p in loader.skipped] + no_pose,
                                 key=lambda f: f["index"]),
        "interrupted": stop.requested is not None,
        "interrupted_by": stop.requested,
        "stopped_at_bad_frame": bad_frame,
        "trajectory_frames": len(keep),
        "all_poses": all_poses,
        "known_poses": None if known is None else known.source,
        "poor_result": [],  # by write_summary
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
    ground_truth = loader.ground_truth()
    summary.update(accuracy(ground_truth, kept_stamps, kept_poses) if kept_poses else {})
    if ground_truth is not None:
        summary["ate_frames"] = summary["ate"]["pairs"] if summary.get("ate_rmse_m") is not None else 0

    def write_summary(checks: list[str], mesh_vertices: Optional[int]) -> None:
        others = {name: status for name, status in outputs.items() if name != summary_path.name}
        summary.update(warnings=checks + failed_lines(others), outputs=others,
                       poor_result=poor_result(len(poses), len(lost_frames), mesh_vertices))
        guarded(outputs, summary_path, lambda p: write_json(p, summary))

    evidence = RunEvidence(depth, loader.depth_scale, loader.format_depth_scale, loader.format_name, lost_frames,
                           len(poses), [poses[i] for i, ok in enumerate(tracked) if ok],
                           [truth[i] for i, ok in enumerate(tracked) if ok], uncertain,
                           summary["ate_frames"] if summary.get("ate_rmse_m") is not None else None,
                           len(kept_poses), len(degenerate), summary.get("ate_rmse_m"), fusion.volume.voxel_size_m)
    write_summary(run_warnings(evidence, None, fusion.volume), None)
    first_summary = outputs[summary_path.name]
    if choices.frame_log is not None:
        log_path = Path(choices.frame_log)
        outputs[log_path.name] = "pending"
        guarded(outputs, log_path, lambda p: write_frame_log(p, rows), record=log_path.parent.resolve() == out.resolve())
    mesh_vertices = guarded(outputs, mesh_path, lambda p: write_mesh(fusion, p)) if mesh_path else None
    if choices.point_cloud:
        guarded(outputs, out / "points.ply", lambda p: write_points(fusion, p))
    if choices.picture and fusion.volume.bounds_m() is None:
        outputs["render.png"] = "skipped: the map is empty"
    elif choices.picture:
        written_mesh = mesh_path if mesh_vertices is not None else None
        guarded(outputs, out / "render.png", lambda p: write_picture(fusion, p, mesh_path=written_mesh))
    if save_map is not None:
        outputs[Path(save_map).name] = "pending"
        guarded(outputs, Path(save_map), fusion.save_map, record=False)
    summary.update({k: v for k, v in fusion.volume.summary().items() if k.startswith(("map_", "swap"))})
    checks = run_warnings(evidence, mesh_vertices, fusion.volume)
    for warning in checks:
        log.warning("warning: %s", warning)
    write_summary(checks, mesh_vertices)
    if first_summary == "written" and outputs[summary_path.name] != "written":
        outputs[summary_path.name] += f"; the one written before {mesh_path.name if mesh_path else 'the end'} is kept"
    return RunResult(out, mesh_path, traj_path, summary_path, summary, fusion if keep_fusion else None, outputs)

"""How a run ends, whatever ended it: the outputs closed each on its own (the videos,
the map of the scans stored), the end-of-run products (frame index, trajectory,
extrinsics, semantic MCAP), the quality check, ``report.html`` and ``run.json`` last."""

from __future__ import annotations

import time
from typing import Any

from semfuse_cli.errors import SemfuseError
from semfuse_cli.export import PoseTrack, RunFolder, write_json_atomic
from semfuse_cli.export.map_source import MapView
from semfuse_cli.export.report_html import REPORT_FILE, build_report_html, write_report_html
from semfuse_cli.geometry import TfTree
from semfuse_cli.geometry.calibration import CameraModels
from semfuse_cli.mapping import SemanticVoxelMap
from semfuse_cli.pipeline.build import Parts
from semfuse_cli.pipeline.config import ProcessConfig
from semfuse_cli.pipeline.drops import DropReport, RunFacts, run_problem, tally_drops
from semfuse_cli.pipeline.ending import Ending, describe_error
from semfuse_cli.pipeline.errors import RunQualityError
from semfuse_cli.pipeline.image_stage import ImageCounts, ImageStage
from semfuse_cli.pipeline.map_output import write_map, write_trajectory_files
from semfuse_cli.pipeline.mcap_stream import McapStream, sensor_extrinsics
from semfuse_cli.pipeline.options import ProcessOptions
from semfuse_cli.pipeline.run_report import camera_report, image_counts
from semfuse_cli.pipeline.runner import Stages
from semfuse_cli.pipeline.scan_stage import ScanCounts, ScanStage
from semfuse_cli.pipeline.timing import StageTimer
from semfuse_cli.taxonomy import Taxonomy


class RunEnd:
    """The end of :class:`semfuse_cli.pipeline.run` 's run (a base of its ``_Run``): the
    attributes below are the run's."""

    config: ProcessConfig
    options: ProcessOptions
    taxonomy: Taxonomy
    timer: StageTimer
    notes: list[str]
    report: dict[str, Any]
    drops: DropReport
    _snapshot: MapView | None
    _track: PoseTrack | None
    _tf: TfTree | None
    _camera_frames: list[str]
    _camera_models: dict[str, CameraModels]

    def _finish(self, run: RunFolder, parts: Parts, stages: Stages | None, ending: Ending) -> None:
        """Close the outputs (the videos, the map of the scans stored) and write run.json,
        whatever ended the run; an error here is kept in ``ending``, after the first."""
        outputs: dict[str, Any] = {}
        if stages is not None:
            self._close_outputs(run, parts, stages, ending, outputs)
            try:
                with self.timer.stage("write_products"):
                    self._products(
                        run,
                        scans=stages.scans,
                        images=next(iter(stages.images.values()), None),
                        voxel_map=parts.voxel_map,
                        mcap=stages.mcap,
                        outputs=outputs,
                    )
            except Exception as err:
                ending.fail(err)
        c = stages.scans.counts if stages is not None else ScanCounts()
        ic = image_counts(stages.images.values() if stages is not None else ())
        sync = self._sync_and_drops(parts, stages, c)
        if ending.status == "complete" and not self.options.window_part:
            self._check_result(parts, c, self.drops, ending)  # a window's: on the flight
        outputs["clouds"] = c.clouds_written
        outputs["clouds_dir"] = str(run.clouds_dir)
        self.report.update(
            {
                "status": ending.status,
                "counts": self._counts(parts, c, ic),
                "dropped": self.drops.to_dict(),
                "sync": sync,
                "timing_ms": self.timer.summary(),
                "load": self.timer.load({"scans": c.scans, "image_frames": ic.frames}),
                "outputs": outputs,
                "completed": self._completed(parts, c, outputs),
                "notes": list(self.notes),
                **ending.as_report(),
                "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            }
        )
        if not self.options.window_part:  # a window's report is the stitch's
            self._write_report(run)
        try:
            self._write_run_json(run)
        except SemfuseError as err:  # the marker without run.json says: incomplete
            ending.fail(err)
        finally:
            run.release_reserve()

    def _sync_and_drops(self, parts: Parts, stages: Stages | None, c: ScanCounts) -> dict[str, Any]:
        """``run.json``'s ``sync`` (and ``cameras``); the drops tallied into ``drops``."""
        stream = parts.stream
        sync: dict[str, Any] = {}
        scan_sync = stream.scan_sync.diagnostics() if stream.scan_sync is not None else None
        image_sync = stream.image_sync.diagnostics() if stream.image_sync is not None else None
        if scan_sync is not None:
            sync["scan"] = scan_sync.to_dict()
        if image_sync is not None:
            sync["image"] = image_sync.to_dict()
        self.report["cameras"] = camera_report(
            parts.selection,
            stream,
            perception=parts.perception,
            models=self._camera_models,
            scans=stages.scans if stages is not None else None,
            images=stages.images if stages is not None else {},
        )
        self.drops = tally_drops(
            stream.stats.undecodable,
            scan_sync,
            image_sync,
            scans_stored=c.scans,
            no_valid_points=stages.no_valid_points if stages is not None else 0,
        )
        return sync

    def _counts(self, parts: Parts, c: ScanCounts, ic: ImageCounts) -> dict[str, Any]:
        """``run.json``'s ``counts``: messages, scans, points, frames, fused labels."""
        stats = parts.stream.stats
        tax = self.taxonomy
        labels = {
            tax.names[i]: int(n) for i, n in enumerate(c.label_histogram[: tax.num_classes]) if n
        }
        out: dict[str, Any] = {
            "messages": dict(stats.messages),
            "undecodable": dict(stats.undecodable),
            "scans": c.scans,
            "valid_points": c.points,
            "points_in_camera_fov": c.points_in_fov,
            "scans_with_rgb": c.with_rgb,
            "scans_with_thermal": c.with_thermal,
            "rgb_frames_matched": ic.frames_seen,
            "image_frames_processed": ic.frames,
            "image_frames_with_depth": ic.with_depth,
            "image_frames_with_thermal": ic.with_thermal,
            "image_frames_smoothed": ic.smoothed,
            "fused_labels": labels,
        }
        if stats.first_error:
            out["first_decode_error"] = stats.first_error
        return out

    def _write_run_json(self, run: RunFolder) -> None:
        """``run.json``; on a full disk, again once the room set aside for it is free."""
        try:
            write_json_atomic(run.file("run.json"), self.report)
        except SemfuseError:
            if not run.release_reserve():
                raise
            write_json_atomic(run.file("run.json"), self.report)

    def _close_outputs(
        self,
        run: RunFolder,
        parts: Parts,
        stages: Stages,
        ending: Ending,
        outputs: dict[str, Any],
    ) -> None:
        """Finish the videos and write the map of the scans stored; each on its own, so
        that one failing (a full disk) does not lose the others."""
        try:
            stages.scans.close()
        except Exception as err:
            ending.fail(err)
        outputs["videos"] = {}
        for stage in stages.images.values():
            try:
                outputs["videos"].update(stage.close())
            except Exception as err:
                stage.abort()
                ending.fail(err)
        voxel_map = parts.voxel_map
        if voxel_map is None or not voxel_map.num_scans:
            return
        if not stages.scans.map_intact:
            self.notes.append("map not written: an error cut a scan's map update in half")
            return
        try:
            with self.timer.stage("write_map"):
                outputs["map"], snapshot = write_map(
                    run,
                    voxel_map,
                    self.config.mapping,
                    self.taxonomy,
                    plys=not self.options.window_part,
                )
                self._snapshot = snapshot or self._snapshot
        except Exception as err:
            ending.fail(err)

    def _check_result(self, parts: Parts, c: ScanCounts, drops: DropReport, ending: Ending) -> None:
        """Fail a run that went to its end but dropped most scans or labeled nothing."""
        traj = parts.ctx.trajectory
        facts = RunFacts(
            scans_stored=c.scans,
            points=c.points,
            labeled_points=c.points - int(c.label_histogram[self.taxonomy.unlabeled_id]),
            points_in_fov=c.points_in_fov,
            lidar_model=parts.perception.lidar is not None,
            camera_models=bool(parts.fuser is not None and parts.fuser.cameras),
            scan_stamps_ns=parts.stream.stats.scan_stamps_ns,
            odometry_ns=(traj.start_ns, traj.end_ns) if traj is not None else None,
            first_decode_error=parts.stream.stats.first_error,
        )
        problem = run_problem(drops, facts)
        if problem is not None:
            ending.fail(RunQualityError(problem))

    def _completed(self, parts: Parts, c: ScanCounts, outputs: dict[str, Any]) -> dict[str, Any]:
        """What the run finished: scans, clouds (and how many are missing), the map."""
        voxel_map = parts.voxel_map
        map_scans = voxel_map.num_scans if voxel_map is not None else 0
        return {
            "scans": c.scans,
            "clouds_written": c.clouds_written,
            "clouds_missing": c.scans - c.clouds_written if self.config.output.clouds else 0,
            "map_scans": map_scans,
            "map_written": "map" in outputs,
            # Every scan with a pose enters the map: the map is whole when it holds them all.
            "map_complete": "map" in outputs and map_scans == c.scans,
            "videos": sorted(outputs.get("videos", {})),
        }

    def _products(
        self,
        run: RunFolder,
        *,
        scans: ScanStage,
        images: ImageStage | None,
        voxel_map: SemanticVoxelMap | None,
        mcap: McapStream | None,
        outputs: dict[str, Any],
    ) -> None:
        """The end-of-run files besides clouds, videos and map: the frame index, the
        trajectory, the extrinsics (into run.json) and the semantic MCAP. A product that
        cannot be written is a note, as a video is: run.json is still written."""
        try:
            index = images.write_frame_index() if images is not None else None
            if index is not None:
                outputs["image_frames"] = index
        except SemfuseError as err:
            self.notes.append(f"image_frames.json: {err}")
        traj = scans.trajectory
        if traj is not None:
            try:
                written, self._track = write_trajectory_files(run, traj, scans.scan_stamps)
                if written is not None:
                    outputs["trajectory"] = written
            except SemfuseError as err:
                self.notes.append(f"trajectory files: {err}")
            frames = [*scans.lidar_frames, *self._camera_frames]
            if self._tf is not None:
                edges = sensor_extrinsics(self._tf, traj.child_frame_id, frames)
                self.report.setdefault("context", {})["static_tf"] = [
                    {
                        "parent": e.parent_frame_id,
                        "child": e.child_frame_id,
                        "transform": e.transform,
                    }
                    for e in edges
                ]
        elif scans.scan_stamps:
            self.notes.append("no odometry: no trajectory files")
        if scans.missing_fields:
            missing = ", ".join(sorted(scans.missing_fields))
            self.notes.append(f"output.cloud_fields: the LiDAR has no {missing}; clouds omit it")
        if mcap is not None:
            try:
                mcap.finish(scans.scan_stamps, voxel_map, self._snapshot)
                outputs["mcap"] = str(mcap.writer.close())
            except SemfuseError as err:
                mcap.writer.abort()
                self.notes.append(f"semantic.mcap: {err}")

    def _write_report(self, run: RunFolder) -> None:
        """``report.html`` from the finished report (a failure is a note, not an error:
        the run's products are all written by now)."""
        outputs = self.report["outputs"]
        outputs["report"] = str(run.file(REPORT_FILE))
        try:
            text = build_report_html(
                self.report,
                taxonomy=self.taxonomy,
                snapshot=self._snapshot,
                track=self._track,
                run_root=run.root,
            )
            write_report_html(run.file(REPORT_FILE), text)
        except Exception as err:  # the report pictures the run; it must not fail it
            del outputs["report"]
            self.notes.append(f"report.html: {describe_error(err)}")
            self.report["notes"] = list(self.notes)

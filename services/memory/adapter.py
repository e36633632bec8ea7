"""Zenoh adapter of the memory (``sage run memory``): keyframes in, text queries answered.

The memory needs nothing but a Zenoh endpoint, so it can run on another machine (remote offload,
docs/operations.md). It takes the newest frame at ``integrate_rate_hz`` (the core's keyframe gate
decides what is integrated), answers ``memory/query`` with memory graph nodes, and administers itself
through ``memory/{save,load,clear,stats}``. Automatic snapshots go to ``snapshot.directory``, and the
newest valid one is restored at start. Save and load address snapshots by name inside that folder
(:mod:`.snapshot_folder`) and do their file I/O outside the memory's lock, so queries, stats and health
keep answering while a snapshot is written or read.

In fleet mode (``fleet.robots``, :mod:`.fleet`) one memory serves several robots: it takes each one's
frames from ``sage/<id>/sensors/rgbd`` (or ``rgbd_compressed``), moves them into the common map frame
and integrates them into the one map (one keyframe gate in that frame: a place one robot has seen is
not integrated again for another), and answers ``sage/<id>/memory/{query,stats}`` in robot ``id``'s map
frame. Save, load and clear stay on the memory's own ``robot_id`` keys: one admin for the shared map.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import ClassVar, Literal

from pydantic import Field

from sage.common.config import ServiceSettings
from sage.common.errors import CodecError, ErrorCode, SageError
from sage.common.frame_compression import decompress_rgbd
from sage.common.ports import Ports
from sage.common.schemas import (
    Ack,
    CompressedRGBDFrame,
    Empty,
    MemoryQuery,
    MemoryReply,
    MemorySnapshot,
    MemoryStats,
    RGBDFrame,
)
from sage.common.service import Service
from sage.common.text_encoder import shared_text_encoder
from sage.common.transport import LatestSubscriber
from sage.services.memory.config import MemoryConfig
from sage.services.memory.core import MemoryCore
from sage.services.memory.embedding import MEMORY_BACKENDS
from sage.services.memory.fleet import FleetConfig, FleetFrames
from sage.services.memory.results import reply_message
from sage.services.memory.snapshot import SnapshotInfo
from sage.services.memory.snapshot_folder import SnapshotFolder, snapshot_name

log = logging.getLogger(__name__)


class MemoryServiceConfig(MemoryConfig):
    """The memory core's config plus where the service takes its frames from."""

    input: Literal["rgbd", "compressed"] = Field(
        default="rgbd",
        description="sensors/rgbd, or sensors/rgbd_compressed (lossless depth) for a remote memory",
    )
    fleet: FleetConfig = Field(default_factory=FleetConfig)


class RobotLink:
    """One robot's side of the memory: its newest frame, and its queries answered in its map frame."""

    def __init__(self, service: MemoryService, robot: str, ports: Ports) -> None:
        self.robot = robot
        self.input_key = ports.input_key("compressed" if service.config.input == "compressed" else "rgbd")
        self._service = service
        self.frames: LatestSubscriber[RGBDFrame]
        if service.config.input == "compressed":
            self.frames = LatestSubscriber(ports.manifest.input("rgbd").suffix, service.metrics)
            ports.subscribe("compressed", self.on_compressed)
        else:
            self.frames = ports.latest("rgbd", RGBDFrame)
        ports.serve("query", self.query)
        ports.serve("stats", service.stats_request)

    def on_compressed(self, message: CompressedRGBDFrame) -> None:
        self.frames.offer(self._service.decompress(message))

    def query(self, request: MemoryQuery) -> MemoryReply:
        return self._service.query(self.robot, request)


class MemoryService(Service[MemoryServiceConfig]):
    name: ClassVar[str] = "memory"
    config_model: ClassVar[type[ServiceSettings]] = MemoryServiceConfig

    def on_configure(self) -> None:
        text = shared_text_encoder()
        self.core = MemoryCore(self.config, MEMORY_BACKENDS.build(self.config, text))
        self._lock = threading.Lock()
        snap = self.config.snapshot
        self._folder = (
            None if snap.directory is None else SnapshotFolder(snap.directory, snap.keep, snap.max_file_bytes)
        )
        if self._folder is not None and snap.restore_on_start:
            with self._lock:
                self.core.restore_latest(self._folder.directory, self._folder.newest())
        ports = self.ports
        self.fleet = FleetFrames(self.config.robot_id, self.config.fleet)
        self._robots = [
            RobotLink(self, robot, ports if robot == self.config.robot_id else ports.for_robot(robot))
            for robot in self.fleet.robots
        ]
        ports.serve("save", self._save)
        ports.serve("load", self._load)
        ports.serve("clear", self._clear)
        if self.config.robot_id not in self.fleet.robots:  # a fleet memory's admin robot: stats too
            ports.serve("stats", self.stats_request)
        self._export_stats()

    def on_activate(self) -> None:
        self.add_loop("integrate", self.config.integrate_rate_hz, self._integrate)

    def served_robots(self) -> tuple[str, ...]:
        """Every robot of the fleet sees the memory alive and healthy (and its own robot, the admin's)."""
        return tuple(dict.fromkeys((self.config.robot_id, *self.config.fleet.robots)))

    def health_detail(self) -> dict[str, object]:
        stats = self._stats()
        return {
            "blocks_used": stats.blocks_used,
            "block_budget": stats.block_budget,
            "regions": stats.regions,
            "keyframes": stats.keyframes_integrated,
            "device": stats.device,
        }

    # -- integration -----------------------------------------------------------------------------------
    def decompress(self, message: CompressedRGBDFrame) -> RGBDFrame:
        """The frame of a compressed one (CodecError, counted by the transport, when it is invalid)."""
        try:
            with self.metrics.stage("decompress"):
                frame = decompress_rgbd(message)
        except ValueError as exc:
            raise CodecError(ErrorCode.INVALID, f"compressed frame {message.header.seq}: {exc}") from exc
        self.metrics.set_gauge(
            "sage_memory_frame_bytes",
            "Bytes of the last compressed frame received",
            float(len(message.rgb) + len(message.depth) + len(message.truth_ids)),
        )
        return frame

    def _integrate(self) -> None:
        """Offer each robot's newest frame to the keyframe gate, in the common frame."""
        taken = [(link, frame) for link in self._robots if (frame := link.frames.take()) is not None]
        if not taken:
            return
        accepted = [self._integrate_frame(link, frame) for link, frame in taken]
        if any(accepted):
            self._export_stats()
        if self._folder is not None:
            self._auto_snapshot(self._folder)

    def _integrate_frame(self, link: RobotLink, frame: RGBDFrame) -> bool:
        """Integrate one robot's frame; a malformed one, or in fleet mode one whose header names another
        robot, is counted and dropped."""
        try:
            if self.config.fleet.robots and frame.header.robot_id != link.robot:
                raise ValueError(
                    f"the frame names robot {frame.header.robot_id!r}, its key is {link.robot}'s"
                )
            T_common_cam = self.fleet.to_common(link.robot, frame.T_map_cam)
            with self._lock, self.metrics.stage("integrate"):
                result = self.core.integrate(
                    frame.rgb,
                    frame.depth,
                    frame.intrinsics.K,
                    T_common_cam,
                    frame.header.stamp_s,
                    frame.sim_truth(),
                    origin=link.robot,
                )
        except ValueError as exc:
            self.metrics.message_rejected(link.input_key, "invalid")
            log.warning("frame %d of %s not integrated: %s", frame.header.seq, link.robot, exc)
            return False
        return result.accepted

    def _auto_snapshot(self, folder: SnapshotFolder) -> None:
        """Write the next numbered snapshot when one is due; the state is copied under the lock, written
        outside it. A save or load request running at the same time defers it to the next iteration."""
        now = time.monotonic()
        with self._lock:
            if not self.core.snapshot_due(now):
                return
            generation, state = self.core.generation, self.core.export_state()
        try:
            with folder.operation("snapshot"), self.metrics.stage("snapshot"):
                info = folder.save(state, "")
        except SageError as exc:
            log.warning("automatic snapshot not written: %s", exc)
            return
        with self._lock:
            self.core.snapshot_written(info, generation, now)

    def _export_stats(self) -> None:
        stats = self._stats()
        m = self.metrics
        m.set_gauge("sage_memory_blocks_used", "TSDF blocks allocated", stats.blocks_used)
        m.set_gauge("sage_memory_block_budget", "TSDF block budget", stats.block_budget)
        m.set_gauge(
            "sage_memory_budget_exhausted",
            "1 when the block budget is exhausted",
            float(stats.budget_exhausted),
        )
        m.set_gauge("sage_memory_regions", "Semantic regions in the dictionary", stats.regions)
        m.set_gauge("sage_memory_bytes_held", "Bytes held by the volume and the regions", stats.bytes_held)
        m.set_gauge("sage_memory_keyframes", "Keyframes integrated since start", stats.keyframes_integrated)
        m.update_gpu_memory()

    # -- requests --------------------------------------------------------------------------------------
    def query(self, robot: str, request: MemoryQuery) -> MemoryReply:
        """Answer ``robot``'s query with nodes (and points) in that robot's map frame."""
        start = time.perf_counter()
        try:
            with self._lock, self.metrics.stage("query"):
                result = self.core.query(request.prompt, request.top_k, request.with_points)
        except ValueError as exc:
            raise SageError(ErrorCode.BAD_REQUEST, str(exc)) from exc
        result = self.fleet.into_robot(robot, result)
        return reply_message(result, request.with_points, time.perf_counter() - start)

    def _snapshot_folder(self) -> SnapshotFolder:
        if self._folder is None:
            raise SageError(
                ErrorCode.NOT_READY, "this memory keeps no snapshots: snapshot.directory is not configured"
            )
        return self._folder

    def _save(self, request: MemorySnapshot) -> Ack:
        """Save as snapshot ``name``, or as the next numbered snapshot, in the snapshot folder."""
        folder = self._snapshot_folder()
        with folder.operation("save"), self.metrics.stage("save"):
            with self._lock:
                generation, state = self.core.generation, self.core.export_state()
            info = folder.save(state, request.name)
        if not request.name:
            with self._lock:
                self.core.snapshot_written(info, generation)
        return Ack(message=f"saved snapshot {snapshot_name(info.path)}")

    def _load(self, request: MemorySnapshot) -> Ack:
        """Load snapshot ``name``, or the newest valid numbered one; the memory is unchanged on error."""
        folder = self._snapshot_folder()
        with folder.operation("load"), self.metrics.stage("load"):
            if request.name:
                state, info = folder.read(request.name)
                try:
                    with self._lock:
                        self.core.adopt(state, info)
                except ValueError as exc:
                    raise SageError(
                        ErrorCode.FAILED, f"snapshot {request.name!r} does not fit: {exc}"
                    ) from exc
            else:
                info = self._restore_newest(folder)
        self._export_stats()
        return Ack(message=f"loaded snapshot {snapshot_name(info.path)}")

    def _restore_newest(self, folder: SnapshotFolder) -> SnapshotInfo:
        """Adopt the newest numbered snapshot that verifies and fits, each read outside the lock."""
        for candidate in folder.newest():
            with self._lock:
                restored = self.core.restore_latest(folder.directory, [candidate])
            if restored is not None:
                return restored
        raise SageError(ErrorCode.NOT_FOUND, "no valid numbered snapshot in the snapshot folder")

    def _clear(self, _: Empty) -> Ack:
        with self._lock:
            self.core.clear()
        self._export_stats()
        return Ack(message="memory cleared")

    def stats_request(self, _: Empty) -> MemoryStats:
        return self._stats()

    def _stats(self) -> MemoryStats:
        with self._lock:
            s = self.core.stats()
        return MemoryStats(
            keyframes_integrated=s.keyframes_integrated,
            frames_received=s.frames_received,
            blocks_used=s.blocks_used,
            block_budget=s.block_budget,
            budget_exhausted=s.budget_exhausted,
            regions=s.regions,
            bytes_held=s.bytes_held,
            device=s.device,
            last_snapshot=s.last_snapshot,
        )

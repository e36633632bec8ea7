"""Zenoh adapter of the detector (``sage run detector``): frames and prompt in, 3D detection nodes out.

The newest frame this replica owns (see :mod:`sage.common.replicas`: replicas split frames by
sequence number) is detected at ``rate_hz``; the lifted nodes go out on ``detector/nodes`` and, at
``overlay_rate_hz``, a JPEG with boxes and masks on ``detector/overlay``.
"""

from __future__ import annotations

import io
import logging
import threading
import time
from collections import OrderedDict, deque
from typing import ClassVar

import numpy as np
from PIL import Image as PilImage

from sage.common.config import ServiceSettings
from sage.common.replicas import ReplicaPartition
from sage.common.schemas import Header, Image, RGBDFrame, TaskPrompt
from sage.common.service import Service
from sage.common.transport import LatestSubscriber
from sage.services.detector.config import DetectorConfig
from sage.services.detector.core import DETECTOR_BACKENDS, DetectionResult, DetectorCore
from sage.services.detector.messages import nodes_message
from sage.services.detector.overlay import overlay

log = logging.getLogger(__name__)

RECENT_FRAMES = 500
"""Sequence numbers of recently processed frames kept for ``sage ping`` (and the scaling test)."""


class DetectorService(Service[DetectorConfig]):
    name: ClassVar[str] = "detector"
    config_model: ClassVar[type[ServiceSettings]] = DetectorConfig

    def on_configure(self) -> None:
        self.core = DetectorCore(self.config, DETECTOR_BACKENDS.build(self.config))
        self._task: TaskPrompt | None = None
        self._lock = threading.Lock()
        ports = self.ports
        self._presence = self.transport.presence()
        self._partition = ReplicaPartition(self._presence, self.name, self.config.instance)
        self._frames: LatestSubscriber[RGBDFrame] = LatestSubscriber(
            ports.manifest.input("rgbd").suffix, self.metrics
        )
        ports.subscribe("rgbd", self._on_frame)
        ports.subscribe("prompt", self._on_prompt)
        self._pub_nodes = ports.publisher("nodes")
        self._pub_overlay = ports.publisher("overlay")
        self._last_overlay = 0.0
        self._seq = 0
        self._owned_at: OrderedDict[int, tuple[int, int]] = OrderedDict()
        self.processed_frames: deque[tuple[int, int, int]] = deque(maxlen=RECENT_FRAMES)
        """(frame seq, replica index, replica count) of the frames detected last, with the share under
        which each was owned when it arrived: while replicas join or leave, a frame can be owned under
        another count than now (:mod:`sage.common.replicas`)."""

    def on_activate(self) -> None:
        self.add_loop("detect", self.config.rate_hz, self._detect)

    def on_deactivate(self) -> None:
        self._presence.close()

    def health_detail(self) -> dict[str, object]:
        index, count = self._partition.share()
        return {
            "backend": self.config.backend,
            "device": self.core.backend.device,
            "replica": f"{index}/{count}",
            "recent_frames": [list(entry) for entry in self.processed_frames],
        }

    def _on_frame(self, frame: RGBDFrame) -> None:
        seq = frame.header.seq
        share = self._partition.owner_share(seq)
        if share is not None:
            with self._lock:
                self._owned_at[seq] = share
                while len(self._owned_at) > RECENT_FRAMES:
                    self._owned_at.popitem(last=False)
            self._frames.offer(frame)

    def _on_prompt(self, prompt: TaskPrompt) -> None:
        with self._lock:
            self._task = prompt

    def _detect(self) -> None:
        with self._lock:
            task = self._task
        frame = self._frames.take()
        if task is None or frame is None:
            return
        try:
            with self.metrics.stage("detect"):
                result = self.core.detect(
                    frame.rgb,
                    frame.depth,
                    frame.intrinsics.K,
                    frame.T_map_cam,
                    task.prompt,
                    frame.sim_truth(),
                    frame.header.seq,
                )
        except ValueError as exc:
            self.metrics.message_rejected(self.ports.input_key("rgbd"), "invalid")
            log.warning("frame %d not detected: %s", frame.header.seq, exc)
            return
        with self._lock:
            index, count = self._owned_at.pop(frame.header.seq, self._partition.share())
        self.processed_frames.append((frame.header.seq, index, count))
        self._seq += 1
        header = Header(robot_id=self.config.robot_id, stamp_s=frame.header.stamp_s, seq=self._seq)
        self._pub_nodes(nodes_message(result, header, task.task_id, task.prompt, frame.header.seq))
        now = time.monotonic()
        if now - self._last_overlay >= 1.0 / self.config.overlay_rate_hz:
            self._last_overlay = now
            self._pub_overlay(self._overlay(header, frame.rgb, result))
        self.metrics.update_gpu_memory()

    def _overlay(self, header: Header, rgb: np.ndarray, result: DetectionResult) -> Image:
        with self.metrics.stage("overlay"):
            picture = overlay(rgb, result)
            buffer = io.BytesIO()
            PilImage.fromarray(picture).save(buffer, format="JPEG", quality=self.config.overlay_jpeg_quality)
        return Image(
            header=header,
            encoding="jpeg",
            width=picture.shape[1],
            height=picture.shape[0],
            data=buffer.getvalue(),
        )

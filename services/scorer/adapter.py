"""Zenoh adapter of the scorer (``sage run scorer``): newest frame and prompts in, similarities out.

Frames arrive on ``sensors/rgbd`` into a ring of one (slow scoring drops frames, never queues them);
the prompts come from the latched ``task/prompt``. At ``rate_hz`` the newest unscored frame is scored
against the task's prompts and published on ``scorer/similarity`` with the frame's pose and stamp.
"""

from __future__ import annotations

import logging
import threading
from typing import ClassVar

from sage.common.config import ServiceSettings
from sage.common.schemas import Header, RGBDFrame, Similarity, TaskPrompt
from sage.common.service import Service
from sage.services.scorer.config import ScorerConfig
from sage.services.scorer.core import SCORER_BACKENDS, ScorerCore

log = logging.getLogger(__name__)


class ScorerService(Service[ScorerConfig]):
    name: ClassVar[str] = "scorer"
    config_model: ClassVar[type[ServiceSettings]] = ScorerConfig

    def on_configure(self) -> None:
        self.core = ScorerCore(self.config, SCORER_BACKENDS.build(self.config))
        self._task: TaskPrompt | None = None
        self._lock = threading.Lock()
        ports = self.ports
        self._frames = ports.latest("rgbd", RGBDFrame)
        ports.subscribe("prompt", self._on_prompt)
        self._publish = ports.publisher("similarity")
        self._seq = 0

    def on_activate(self) -> None:
        self.add_loop("score", self.config.rate_hz, self._score)

    def health_detail(self) -> dict[str, object]:
        task = self._task
        return {
            "backend": self.config.backend,
            "device": self.core.backend.device,
            "prompts": [] if task is None else task.prompts,
        }

    def _on_prompt(self, prompt: TaskPrompt) -> None:
        with self._lock:
            self._task = prompt
        log.info("scoring against %s for task %s", prompt.prompts, prompt.task_id)

    def _score(self) -> None:
        with self._lock:
            task = self._task
        if task is None:
            return
        frame = self._frames.take()
        if frame is None:
            return
        try:
            with self.metrics.stage("score"):
                values = self.core.score(frame.rgb, task.prompts, frame.sim_truth())
        except ValueError as exc:
            self.metrics.message_rejected(self.ports.input_key("rgbd"), "invalid")
            log.warning("frame %d not scored: %s", frame.header.seq, exc)
            return
        self._seq += 1
        self._publish(
            Similarity(
                header=Header(robot_id=self.config.robot_id, stamp_s=frame.header.stamp_s, seq=self._seq),
                task_id=task.task_id,
                prompts=task.prompts,
                values=[float(v) for v in values],
                camera_pose=frame.camera_pose,
                frame_seq=frame.header.seq,
            )
        )
        self.metrics.update_gpu_memory()

"""Ultralytics writes a settings file where YOLO_CONFIG_DIR points (the home folder otherwise)."""

from __future__ import annotations

import os
import tempfile

os.environ.setdefault("YOLO_CONFIG_DIR", tempfile.mkdtemp(prefix="sage-yolo-config-"))

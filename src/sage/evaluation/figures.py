"""Figure output shared by the report's sections: one size, one resolution, the figure closed after."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt


def save_figure(fig: Any, path: Path) -> None:
    """Write ``fig`` as a PNG at 100 dpi and free it (a report draws dozens of figures in one process)."""
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)

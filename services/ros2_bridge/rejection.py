"""The one error every conversion of a ROS message raises: a metrics label and a one-line reason.

A robot sends whatever its drivers send; a message the bridge cannot convert faithfully is refused
with a reason a robot engineer can act on (which field, what was expected), counted under a short
label, and never allowed to end the service.
"""

from __future__ import annotations


class RosInputError(ValueError):
    """A ROS message refused: ``label`` is the metrics label (few values), the message says why."""

    def __init__(self, label: str, message: str) -> None:
        super().__init__(message)
        self.label = label

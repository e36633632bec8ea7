"""Process exit codes of every ``sage`` command and service, one scheme for all (README, ``sage --help``).

Scripts and supervisors (``sage up``, compose healthchecks, CI) branch on these, so each failure a user
can act on differently has its own code.
"""

from __future__ import annotations

from enum import IntEnum


class ExitCode(IntEnum):
    """What a process's exit status means."""

    OK = 0
    """Done; for ``sage search``: every target found (by this robot or, in a fleet, another)."""
    NOT_FOUND = 1
    """Ran to the end but did not succeed: a target not found, a check that failed."""
    USAGE = 2
    """Bad command line or config: fix the arguments (argparse uses 2 too)."""
    UNREACHABLE = 3
    """No stack reachable, or a service it needs is missing: start it or check the endpoint."""
    REFUSED = 4
    """A service answered with an error reply: the request was refused or failed there."""
    MISSING_MODEL = 5
    """A model, weight file or other local file the process needs is not there: get it, then start again."""

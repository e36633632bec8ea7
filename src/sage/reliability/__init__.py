"""The reliability check: a local stack under malformed input, kills, a kill mid-snapshot and a soak.

:func:`~sage.reliability.check.check_reliability` runs it (``sage check reliability``; a bounded form in
the test suite); :mod:`.fuzz` builds the malformed payloads, :mod:`.probes` reads what the stack says
about itself (metrics pages, process memory).
"""

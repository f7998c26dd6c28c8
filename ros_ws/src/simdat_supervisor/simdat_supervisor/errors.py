"""The exception tree of simdat_supervisor: every error a user can cause derives from SimdatError.

Messages name the file, key, value or interface at fault, so the CLI can print them on one line.
"""

# Exit codes of the supervisor process (and of `simdat run`), one per way a run can end.
EXIT_CONFIG = 2          # a bad parameter, scenario or client
EXIT_STALL = 3           # a client stalled and the stall policy aborted the run
EXIT_INTERRUPTED = 130   # Ctrl-C: stopped at a tick boundary, recording finalised


class SimdatError(Exception):
    """Root of all simdat_supervisor errors."""


class ConfigError(SimdatError):
    """A scenario, parameter or option is invalid; the message names file, key and reason."""


class StallError(SimdatError):
    """A client did not acknowledge a tick within the diagnostic timeout."""


class RecordingError(SimdatError):
    """A recording or export cannot be written or read."""


class InterconnectError(SimdatError):
    """The CAN interconnect failed: bad frame, unknown or unavailable python-can interface."""

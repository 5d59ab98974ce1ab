"""The SIL launcher: one bus session (candump, processes with roles and readiness handshakes,
ordered stop, outputs collected) for every SIL run. See README.md in this folder."""
from .session import EXIT_BUS, BusSession, LaunchError, Proc  # noqa: F401
from . import candump  # noqa: F401

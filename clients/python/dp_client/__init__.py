"""Python client of the crane-vessel DP pipeline (docs/protocol.md): ctypes mirrors of every
payload, attaching to a run by name, subscribers, and a `Stage` helper to take a pipeline role."""

from . import payloads
from .payloads import PAYLOADS
from .run import CHANNELS, Run, RunNotFound

__all__ = ["payloads", "PAYLOADS", "CHANNELS", "Run", "RunNotFound"]

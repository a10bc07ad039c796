"""Format adapters: one module (or package) per format, each reading files to a FrameSet and
rendering a Timeline back from the original frames.  :mod:`.registry` chooses one by suffix."""
from __future__ import annotations

from .base import FormatAdapter, Source, atomic_output
from .registry import adapter_for_name, adapter_for_path, read_inputs, register

__all__ = ["FormatAdapter", "Source", "atomic_output", "adapter_for_name", "adapter_for_path", "read_inputs",
           "register"]

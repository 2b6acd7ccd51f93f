"""ReSTIR Lab study tools (Python side of the renderer)."""

from .exr import read_exr, write_exr

__all__ = ["read_exr", "write_exr"]
__version__ = "0.1.0"

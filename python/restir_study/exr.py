"""Read and write the renderer's EXR images (linear float RGB) with the OpenEXR 3.x bindings.

`read_exr(path)` returns a float32 array of shape (H, W, 3), row 0 at the top, as the
renderer writes it (R, G, B float channels; its .var.exr files have the same layout).
`write_exr(path, array)` writes an (H, W, 3) or (H, W) array as float R, G, B channels.
"""

from __future__ import annotations

import os

import numpy as np
import OpenEXR

__all__ = ["read_exr", "write_exr"]


def _channel_array(channels: dict, name: str) -> np.ndarray | None:
    ch = channels.get(name)
    return None if ch is None else np.asarray(ch.pixels)


def read_exr(path: str | os.PathLike) -> np.ndarray:
    """The first part's R, G, B channels (or an RGB/RGBA group, or a single Y channel replicated)
    as a float32 array of shape (H, W, 3)."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(path)
    with OpenEXR.File(path, separate_channels=True) as f:
        channels = f.channels()
        r, g, b = (_channel_array(channels, c) for c in ("R", "G", "B"))
        if r is not None and g is not None and b is not None:
            img = np.stack([r, g, b], axis=-1)
        elif "Y" in channels:
            y = _channel_array(channels, "Y")
            img = np.stack([y, y, y], axis=-1)
        else:
            raise ValueError(f"{path}: no R,G,B or Y channels (has {sorted(channels)})")
    return np.ascontiguousarray(img, dtype=np.float32)


def write_exr(path: str | os.PathLike, array) -> None:
    """Write an (H, W, 3) or (H, W) array as 32-bit float R, G, B channels (ZIP compressed)."""
    a = np.asarray(array, dtype=np.float32)
    if a.ndim == 2:
        a = np.stack([a, a, a], axis=-1)
    if a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f"write_exr: expected an HxWx3 or HxW array, got shape {a.shape}")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    channels = {c: np.ascontiguousarray(a[:, :, i]) for i, c in enumerate("RGB")}
    with OpenEXR.File(header, channels) as f:
        f.write(os.fspath(path))

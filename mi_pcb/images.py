"""Reading and writing images: EXR (via Mitsuba's Bitmap), with a JSON sidecar; every
file is written atomically (:mod:`mi_pcb.atomic_write`)."""

import json

import mitsuba as mi
import numpy as np

from .atomic_write import atomic_path, write_text

#: The largest finite half float: a half copy clips to it (beyond it a half is inf).
HALF_MAX = 65504.0


def write_exr(path, image, half=False, metadata=None):
    """Writes an RGB image (H, W, 3) to an EXR that any viewer opens; optional JSON sidecar.
    A `half` copy is clipped to +-HALF_MAX, so that fireflies stay finite in it."""
    image = np.asarray(image, np.float32)
    if half:
        image = np.clip(image, -HALF_MAX, HALF_MAX)  # half floats overflow to inf above it
    bitmap = mi.Bitmap(np.ascontiguousarray(image), mi.Bitmap.PixelFormat.RGB)
    if half:
        bitmap = bitmap.convert(component_format=mi.Struct.Type.Float16)
    with atomic_path(path) as tmp:
        bitmap.write(tmp, mi.Bitmap.FileFormat.OpenEXR)
    if metadata is not None:
        write_text(path + '.json', json.dumps(metadata, indent=2, sort_keys=True) + '\n')


def write_preview(path, image):
    """Writes a tone-mapped 8-bit preview (PNG, sRGB) of a linear image."""
    with atomic_path(path) as tmp:
        mi.util.write_bitmap(tmp, image, write_async=False)


def read_exr(path):
    """An EXR as a float32 (H, W, 3) numpy array."""
    bitmap = mi.Bitmap(path).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, False)
    return np.array(bitmap)


def read_metadata(path):
    with open(path + '.json') as f:
        return json.load(f)

"""Reading and writing images: EXR (via Mitsuba's Bitmap), with a JSON sidecar."""

import json

import mitsuba as mi
import numpy as np


def write_exr(path, image, half=False, metadata=None):
    """Writes an RGB image (H, W, 3) to an EXR that any viewer opens; optional JSON sidecar."""
    bitmap = mi.Bitmap(np.ascontiguousarray(np.asarray(image, np.float32)),
                       mi.Bitmap.PixelFormat.RGB)
    if half:
        bitmap = bitmap.convert(component_format=mi.Struct.Type.Float16)
    bitmap.write(path)
    if metadata is not None:
        with open(path + '.json', 'w') as f:
            json.dump(metadata, f, indent=2, sort_keys=True)
            f.write('\n')


def read_exr(path):
    """An EXR as a float32 (H, W, 3) numpy array."""
    bitmap = mi.Bitmap(path).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, False)
    return np.array(bitmap)


def read_metadata(path):
    with open(path + '.json') as f:
        return json.load(f)

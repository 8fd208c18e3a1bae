"""Intel Open Image Denoise (the optional ``pyoidn`` package) for rendered images, with
albedo and normal guides from Mitsuba's ``aov`` integrator.

On ``cuda_ad_rgb`` the images stay on the GPU (Torch CUDA tensors, which pyoidn denoises
on its CUDA device); elsewhere they are NumPy arrays denoised on OIDN's CPU device. OIDN
needs a box pixel filter: under a wider filter the noise is correlated between pixels
and it removes little of it.
"""

import drjit as dr
import mitsuba as mi
import numpy as np

#: What to do when no denoiser can be had.
INSTALL_HINT = "pyoidn is not installed (pip install 'mi_pcb[oidn]')"


def available():
    try:
        import pyoidn  # noqa: F401
    except ImportError:
        return False
    return True


class Denoiser:
    """``denoiser(scene, image, spp, seed)``: `image` (H, W, 3) denoised as HDR, guided by
    albedo and shading normals rendered at the same spp. ``device`` is 'cuda' or 'cpu'."""

    def __init__(self):
        import pyoidn
        self._denoise = pyoidn.denoise
        self.device = 'cpu'
        if mi.variant().startswith('cuda'):
            import torch
            if torch.cuda.is_available():
                self.device = 'cuda'
        self.guides = mi.load_dict({'type': 'aov', 'aovs': 'albedo:albedo,nn:sh_normal'})

    def __call__(self, scene, image, spp, seed=0):
        guides = mi.render(scene, integrator=self.guides, spp=spp, seed=seed)
        color, albedo, normal = image[..., 0:3], guides[..., 0:3], guides[..., 3:6]
        if self.device == 'cuda':
            import torch
            dr.eval(color, albedo, normal)
            tensors = [t.torch().contiguous() for t in (color, albedo, normal)]
            out = self._denoise(*tensors, hdr=True)
            torch.cuda.synchronize()
            return mi.TensorXf(out)
        arrays = [np.ascontiguousarray(t.numpy()) for t in (color, albedo, normal)]
        return mi.TensorXf(self._denoise(*arrays, hdr=True))

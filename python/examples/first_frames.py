"""The first frames of two methods against a reference, from Python (docs/python.md)."""
import numpy as np

import restirlab

scene = restirlab.Scene("city", width=240, height=135)
ref, spp, rel_err = restirlab.reference(scene, spp=128)
print(f"reference: {spp} spp, relative standard error {rel_err:.3f}")
for method, keys in [("restir", {}), ("restir-bvh", {"bvh.mode": "defensive"})]:
    r = restirlab.Renderer(scene, method, keys=keys)
    for frame in range(1, 5):
        report = r.render()  # one frame; the GIL is released while it renders
        rmse = np.sqrt(np.mean((r.accumulated() - ref) ** 2))
        print(f"{method:10s} frame {frame}: {report['ms']:5.1f} ms, RMSE {rmse:.4f}")

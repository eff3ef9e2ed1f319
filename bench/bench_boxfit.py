"""Boxes fitted to convex parts (objects/boxfit.py) against one bounding box per part.

Per shape: the boxes used, the volume error vol(boxes xor parts) / vol(parts) on fresh sample
points, the volume the boxes hold, the bounding boxes' error, and the fit's time.

    python -m bench.bench_boxfit
"""

from __future__ import annotations

import time

import trimesh

from bench.common import header
from mjx_preafford.objects import make_object
from mjx_preafford.objects.boxfit import fit_boxes


def main():
    header("boxes fitted to convex parts")
    cases = {"sphere": [trimesh.creation.icosphere(3, 0.04).vertices],
             "cylinder": [trimesh.creation.cylinder(0.03, 0.1, sections=32).vertices]}
    for c in ("can", "bowl", "mug", "bottle", "plate", "phone"):
        cases[c] = list(make_object(c, 0).hulls)  # the procedural parts, as a loaded mesh's hulls
    print("| shape | parts | boxes | volume error | boxes' volume | one bounding box per part | fit s |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, hulls in cases.items():
        t = time.perf_counter()
        f = fit_boxes(hulls)
        print(f"| {name} | {len(hulls)} | {len(f.boxes)} | {100 * f.error:.1f} % | {f.volume_ratio:.2f}x | "
              f"{100 * f.bounding_error:.1f} % | {time.perf_counter() - t:.1f} |", flush=True)


if __name__ == "__main__":
    main()

"""Metric depth from an image and a CSV of sparse points, with the `spade` module (docs/python.md).

  PYTHONPATH=build/src/spade/python /usr/bin/python3 examples/python/depth_from_points.py IMAGE POINTS.csv \
      [FRAME_HEIGHT FRAME_WIDTH] [WEIGHTS.pt BACKBONE.pth]

Without weights it runs the weight-free edge-aware completion. Writes depth.npy, depth.png (colour view) and
sigma.tiff (per-pixel standard deviation, metres) in the current folder.
"""
import sys

if len(sys.argv) not in (3, 5, 7):
    sys.exit(__doc__)

import numpy as np  # noqa: E402 (usage first, even without the module on the path)

import spade  # noqa: E402

image, csv = sys.argv[1], sys.argv[2]
rgb = spade.read_image(image)                                           # HxWx3 uint8 RGB
frame = tuple(map(int, sys.argv[3:5])) if len(sys.argv) > 4 else rgb.shape[:2]  # the CSV's pixel frame
points = spade.read_sparse(csv, frame=frame)                            # Nx3 (row, column, depth m)
weights = dict(weights=sys.argv[5], backbone=sys.argv[6]) if len(sys.argv) > 6 else dict(weight_free=True)
estimator = spade.DepthEstimator(**weights)
result = estimator.estimate(rgb, points, frame=frame)                   # depth and sigma: HxW float32 metres
np.save("depth.npy", result.depth)
low, high = spade.write_color("depth.png", result.depth, colour_bar=True)
spade.write_depth("sigma.tiff", result.confidence)
print(f"{estimator.stage2}: {len(points)} points -> {result.depth.shape[0]}x{result.depth.shape[1]} depth, "
      f"median {np.nanmedian(result.depth):.2f} m (colour range {low:.2f}-{high:.2f} m), "
      f"median sigma {np.nanmedian(result.confidence):.3f} m, {result.timings['total_ms']:.0f} ms")

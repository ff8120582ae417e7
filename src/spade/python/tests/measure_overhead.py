"""The cost of a Python call over the C++ call (not a test; docs/python.md quotes its output).

  PYTHONPATH=build/src/spade/python /usr/bin/python3 src/spade/python/tests/measure_overhead.py \
      [--shared ../shared] [--repeat 15] [--hashinit] [--reference build/src/spade/python/spade_py_reference]

For one FLSea frame (608x968, 398 points): the median over --repeat calls of the wall time of
DepthEstimator.estimate in Python, of the C++ call's own DepthEstimate::timings.total_ms in the same calls
(same process), their difference, and, with --reference, the C++ reference program's timing loop (another
process, the same calls without Python).
"""

import argparse
import pathlib
import statistics
import subprocess
import tempfile
import time

import spade


def measure(est, rgb, points, frame, repeat):
    est.estimate(rgb, points, frame=frame)  # warm-up
    wall, total = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = est.estimate(rgb, points, frame=frame)
        wall.append((time.perf_counter() - t0) * 1e3)
        total.append(r.timings["total_ms"])
    over = [w - t for w, t in zip(wall, total)]
    return statistics.median(wall), statistics.median(total), statistics.median(over), min(over), max(over)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--shared", default=str(pathlib.Path(__file__).resolve().parents[5] / "shared"))
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--hashinit", action="store_true", help="also the hashinit networks (336x448; slow on CPU)")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--reference", default="")
    a = ap.parse_args()
    flsea = pathlib.Path(a.shared) / "data" / "flsea"
    fid = "16233044541765633"
    rgb_path, csv_path = flsea / "rgb" / f"{fid}.tiff", flsea / "sparse_csv" / f"{fid}_features.csv"
    rgb = spade.read_image(rgb_path)
    points = spade.read_sparse(csv_path, frame=(240, 320))
    modes = [("weight-free", dict(weight_free=True), ["--weight-free"])]
    if a.hashinit:
        table = pathlib.Path(a.shared) / "fixtures" / "spade_keys.tsv"
        modes.append(("hashinit 336x448", dict(hashinit_table=table), ["--hashinit", str(table)]))
    print(f"spade {spade.__version__}, frame {fid} {rgb.shape[0]}x{rgb.shape[1]}, {len(points)} points, "
          f"median of {a.repeat} calls (ms)")
    for name, kwargs, ref_args in modes:
        est = spade.DepthEstimator(threads=a.threads, **kwargs)
        wall, total, over, lo, hi = measure(est, rgb, points, (240, 320), a.repeat)
        line = (f"{name:18s} python estimate {wall:9.2f}   C++ total_ms (same calls) {total:9.2f}   "
                f"overhead {over:6.2f} (min {lo:.2f}, max {hi:.2f})")
        if a.reference:
            with tempfile.TemporaryDirectory() as out:
                cmd = [a.reference, "--image", str(rgb_path), "--sparse", str(csv_path), "--sparse-frame", "240x320",
                       "--out-dir", out, "--repeat", str(a.repeat + 1), *ref_args]
                if a.threads:
                    cmd += ["--threads", str(a.threads)]
                res = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.split()
                line += f"   C++ program: wall {float(res[3]):9.2f}, total_ms {float(res[1]):9.2f}"
        print(line, flush=True)


if __name__ == "__main__":
    main()

"""Round trips of every file format of docs/formats.md the build supports, through the C++ readers and writers."""

import numpy as np
import pytest

import spade


def depth_map(height=30, width=40, seed=0):
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.2, 11.5, (height, width)).astype(np.float32)
    d[0, 0] = np.nan  # invalid pixels: NaN and 0 are written as 0 and read back as NaN
    d[1, 2] = 0
    d[2, 3] = -1
    return d


def expected(d):
    e = d.copy()
    e[~(np.isfinite(e) & (e > 0))] = np.nan
    return e


FLOAT_FORMATS = [".npy", ".tiff", ".tif", ".pfm"] + ([".exr"] if spade.HAVE_OPENEXR else [])


@pytest.mark.parametrize("ext", FLOAT_FORMATS)
def test_float_depth_round_trip_is_exact(tmp_path, ext):
    d = depth_map()
    path = tmp_path / f"depth{ext}"
    spade.write_depth(path, d)
    back = spade.read_depth(path)
    assert back.dtype == np.float32 and back.shape == d.shape
    np.testing.assert_array_equal(back, expected(d))
    if ext == ".npy":  # a plain float32 .npy NumPy reads, invalid pixels 0
        raw = np.load(path)
        np.testing.assert_array_equal(raw, np.nan_to_num(expected(d), nan=0.0))


@pytest.mark.parametrize("unit, factor", [("mm", 1000.0), ("kitti", 256.0), ("m16", 1.0)])
def test_png_depth_round_trip_is_quantised(tmp_path, unit, factor):
    d = depth_map()
    path = tmp_path / "depth.png"
    spade.write_depth(path, d, png_unit=unit)
    with pytest.raises(ValueError, match="explicit encoding"):
        spade.read_depth(path)  # 16-bit files need their unit
    back = spade.read_depth(path, encoding=unit)
    want = expected(d)
    q = np.round(np.nan_to_num(want, nan=0.0).astype(np.float64) * factor)
    want = np.where(q > 0, q / factor, np.nan).astype(np.float32)
    np.testing.assert_allclose(back, want, rtol=1e-6, equal_nan=True)


def test_numpy_written_files_are_read(tmp_path):
    d = depth_map()
    np.save(tmp_path / "np.npy", d)
    np.testing.assert_array_equal(spade.read_depth(tmp_path / "np.npy"), expected(d))
    np.save(tmp_path / "np64.npy", d.astype(np.float64))
    np.testing.assert_array_equal(spade.read_depth(str(tmp_path / "np64.npy")), expected(d))
    mm = np.nan_to_num(np.round(expected(d) * 1000), nan=0).astype(np.uint16)
    np.save(tmp_path / "mm.npy", mm)
    np.testing.assert_allclose(spade.read_depth(tmp_path / "mm.npy", encoding="mm"),
                               np.where(mm > 0, mm / 1000.0, np.nan).astype(np.float32), rtol=1e-7, equal_nan=True)


def test_write_depth_checks_its_arguments(tmp_path):
    with pytest.raises(TypeError, match=r"depth: expected a C-contiguous HxW float32 array \(metres\), got float64"):
        spade.write_depth(tmp_path / "d.npy", np.ones((4, 4)))
    with pytest.raises(ValueError, match="png_unit"):
        spade.write_depth(tmp_path / "d.png", np.ones((4, 4), np.float32), png_unit="auto")
    with pytest.raises(ValueError, match="png_unit|choices|mm"):
        spade.write_depth(tmp_path / "d.png", np.ones((4, 4), np.float32), png_unit="cm")
    with pytest.raises(ValueError, match="d.xyz"):
        spade.write_depth(tmp_path / "d.xyz", np.ones((4, 4), np.float32))


def test_sparse_csv_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(3)
    pts = np.stack([rng.uniform(0, 240, 50), rng.uniform(0, 320, 50), rng.uniform(0.2, 11, 50)], 1).astype(np.float32)
    path = tmp_path / "points.csv"
    spade.write_sparse_csv(path, pts)
    assert path.read_text().splitlines()[0] == "row,column,depth"
    back = spade.read_sparse(path, frame=(240, 320))
    assert back.dtype == np.float32 and back.shape == (50, 3)
    np.testing.assert_array_equal(back, pts)
    spade.write_sparse_csv(path, pts.astype(np.float64))
    np.testing.assert_array_equal(spade.read_sparse(path, frame=(240, 320)), pts)
    with pytest.raises(ValueError, match="pixel frame"):  # text points need their frame
        spade.read_sparse(path)
    # points outside a smaller frame are dropped (the library's cleaning)
    assert len(spade.read_sparse(path, frame=(120, 160))) < 50
    with pytest.raises(ValueError, match="points: row 1"):
        bad = pts.copy()
        bad[1, 0] = np.nan
        spade.write_sparse_csv(path, bad)
    with pytest.raises(ValueError, match="no point to write"):  # read_sparse would refuse the file
        spade.write_sparse_csv(tmp_path / "empty.csv", np.zeros((0, 3), np.float32))
    assert not (tmp_path / "empty.csv").exists()


def test_sparse_depth_image_gives_points_at_pixel_centres(tmp_path):
    s = np.zeros((24, 32), np.float32)
    s[3, 5] = 2.5
    s[10, 20] = 7.25
    np.save(tmp_path / "sparse.npy", s)
    pts = spade.read_sparse(tmp_path / "sparse.npy")
    np.testing.assert_array_equal(pts, np.array([[3.5, 5.5, 2.5], [10.5, 20.5, 7.25]], np.float32))
    spade.write_depth(tmp_path / "sparse.png", s, png_unit="mm")
    pts_png = spade.read_sparse(tmp_path / "sparse.png", encoding="mm")
    np.testing.assert_allclose(pts_png, pts, rtol=1e-6)


@pytest.mark.parametrize("ext", [".png", ".tiff"])
def test_image_round_trip(tmp_path, ext):
    rng = np.random.default_rng(4)
    rgb = rng.integers(0, 256, (20, 30, 3), dtype=np.uint8)
    spade.write_image(tmp_path / f"im{ext}", rgb)
    back = spade.read_image(tmp_path / f"im{ext}")
    assert back.dtype == np.uint8 and back.shape == (20, 30, 3)
    np.testing.assert_array_equal(back, rgb)  # RGB order kept (OpenCV's BGR converted both ways)
    grey = rgb[:, :, 0].copy()
    spade.write_image(tmp_path / "grey.png", grey)
    np.testing.assert_array_equal(spade.read_image(tmp_path / "grey.png"), np.repeat(grey[:, :, None], 3, axis=2))


def test_write_color(tmp_path):
    d = depth_map(60, 80)
    low, high = spade.write_color(tmp_path / "c.png", d, min=0.5, max=10.0)
    assert (low, high) == (0.5, 10.0)
    c = spade.read_image(tmp_path / "c.png")
    assert c.shape == (60, 80, 3)
    assert np.all(c[0, 0] == 0)  # invalid: black
    low, high = spade.write_color(tmp_path / "auto.png", d, colour_bar=True, colormap="inferno")
    assert 0.2 < low < high < 11.5
    assert spade.read_image(tmp_path / "auto.png").shape[1] > 80  # the bar is appended on the right
    with pytest.raises(ValueError, match="min, max"):
        spade.write_color(tmp_path / "c.png", d, min=1.0)
    with pytest.raises(ValueError, match="turbo"):
        spade.write_color(tmp_path / "c.png", d, colormap="jet")


def test_paths_may_be_pathlib_and_errors_name_the_file(tmp_path):
    with pytest.raises(ValueError, match="missing.tif"):
        spade.read_depth(tmp_path / "missing.tif")
    with pytest.raises(ValueError, match="missing.png"):
        spade.read_image(tmp_path / "missing.png")
    with pytest.raises(TypeError, match="path"):
        spade.read_image(42)


def test_a_path_with_a_nul_character_is_refused_not_cut(tmp_path):
    # The OS would end the path at the NUL and read a.tif instead of what was named.
    good = tmp_path / "a.tif"
    spade.write_depth(good, np.ones((2, 3), np.float32))
    with pytest.raises(ValueError, match="NUL"):
        spade.read_depth(str(good) + "\0.npy")
    with pytest.raises(ValueError, match="NUL"):
        spade.write_depth(str(tmp_path / "b.tif") + "\0x", np.ones((2, 3), np.float32))


def test_file_names_that_are_not_utf8_work(tmp_path):
    # os.listdir gives such names (old Latin-1 data sets) as str with surrogate escapes; bytes paths work too.
    raw = bytes(tmp_path) + b"/lat\xe9.tif"
    spade.write_depth(raw, np.full((2, 3), 1.5, np.float32))
    name = [n for n in __import__("os").listdir(tmp_path) if n.startswith("lat")][0]
    assert name == "lat\udce9.tif"
    np.testing.assert_array_equal(spade.read_depth(tmp_path / name), np.full((2, 3), 1.5, np.float32))
    with pytest.raises(ValueError, match="lat\udce9-missing.tif"):  # the message carries the name back
        spade.read_depth(tmp_path / "lat\udce9-missing.tif")


def test_the_pixel_limit_can_be_raised_from_python(tmp_path):
    path = tmp_path / "i.png"
    spade.write_image(path, np.zeros((40, 50, 3), np.uint8))
    with pytest.raises(spade.Error, match="above the .* limit .*max_pixels= in Python"):
        spade.read_image(path, max_pixels=1999)
    assert spade.read_image(path, max_pixels=2000).shape == (40, 50, 3)
    depth = tmp_path / "d.npy"
    spade.write_depth(depth, np.ones((40, 50), np.float32))
    with pytest.raises(spade.Error, match="max_pixels= in Python"):
        spade.read_depth(depth, max_pixels=100)
    assert spade.read_depth(depth, max_pixels=2000).shape == (40, 50)
    with pytest.raises(spade.Error, match="max_pixels"):
        spade.read_image(path, max_pixels=0)

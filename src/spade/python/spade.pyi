"""Type stub of the `spade` extension module (src/spade/python; docs/python.md).

Units: depth and sigma in metres, pixel coordinates (row, column) in the corner-origin frame, times in ms.
Images: HxWx3 uint8 RGB; depth maps: HxW float32, NaN where invalid.
"""

import os
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str
HAVE_OPENCV: bool
HAVE_OPENEXR: bool

_PathLike = Union[str, bytes, "os.PathLike[str]", "os.PathLike[bytes]"]
_Size = Tuple[int, int]  # (height, width), pixels
_ImageU8 = npt.NDArray[np.uint8]  # HxWx3 (RGB) uint8, C-contiguous
_FloatMap = npt.NDArray[np.float32]  # HxW float32, C-contiguous
# Nx3 float32/float64 rows of (row, column, depth m), or an HxW float32 sparse depth map (0 = empty)
_Points = Union[npt.NDArray[np.float32], npt.NDArray[np.float64]]

class Error(ValueError):
    """The library rejected an input (argument, file, option); the message says which and why."""

class Alignment:
    """Global alignment z~ = scale * z + shift (inverse depth, 1/m)."""

    @property
    def mode(self) -> str: ...  # 'affine', 'scale-only', 'laser'; 'none' weight-free
    @property
    def scale(self) -> float: ...  # (1/m) per unit of relative inverse depth
    @property
    def shift(self) -> float: ...  # 1/m
    @property
    def points_used(self) -> int: ...
    @property
    def rejected_range(self) -> int: ...
    @property
    def rejected_zero_relative(self) -> int: ...
    @property
    def robust_outliers(self) -> int: ...
    @property
    def reason(self) -> str: ...
    def as_dict(self) -> Dict[str, Any]: ...

class Estimate:
    """The result of DepthEstimator.estimate for one frame."""

    @property
    def depth(self) -> _FloatMap: ...  # metres, NaN invalid
    @property
    def confidence(self) -> Optional[_FloatMap]: ...  # sigma, metres, NaN invalid
    @property
    def sigma(self) -> Optional[_FloatMap]: ...  # the same array as confidence
    @property
    def network_inverse(self) -> Optional[_FloatMap]: ...  # network size, 1/m
    @property
    def relative(self) -> Optional[_FloatMap]: ...  # network size, unitless
    @property
    def alignment(self) -> Alignment: ...
    @property
    def stage2(self) -> str: ...  # 'spade', 'ga-scalemap', 'ga', 'edge-aware'
    @property
    def timings(self) -> Dict[str, float]: ...  # preprocess_ms ... total_ms
    @property
    def sparse_pixels(self) -> int: ...
    @property
    def sparse_dropped(self) -> int: ...

class DepthEstimator:
    def __init__(
        self,
        weights: Optional[_PathLike] = None,
        backbone: Optional[_PathLike] = None,
        device: str = "cpu",
        precision: str = "fp32",
        threads: int = 0,
        weight_free: bool = False,
        hashinit_table: Optional[_PathLike] = None,
        stage2: Optional[str] = None,
        network_size: Optional[_Size] = None,
        retain_freed_memory: bool = False,
        cuda_graphs: bool = False,
    ) -> None: ...
    def estimate(
        self,
        rgb: _ImageU8,
        points: _Points,
        frame: Optional[_Size] = None,
        output_size: Optional[_Size] = None,
    ) -> Estimate: ...
    def estimate_batch(
        self,
        rgbs: Sequence[_ImageU8],
        points: Sequence[_Points],
        frames: Optional[Sequence[Optional[_Size]]] = None,
        output_size: Optional[_Size] = None,
    ) -> List[Estimate]: ...
    @property
    def stage2(self) -> str: ...
    @property
    def weights_summary(self) -> str: ...
    @property
    def has_refinement(self) -> bool: ...
    @property
    def network_size(self) -> _Size: ...
    @property
    def device(self) -> str: ...
    @property
    def cuda_graph_status(self) -> str: ...

def read_depth(path: _PathLike, encoding: Optional[str] = None, max_pixels: int = 50000000) -> _FloatMap: ...
def write_depth(path: _PathLike, depth: _FloatMap, png_unit: str = "mm") -> None: ...
def read_sparse(
    path: _PathLike, frame: Optional[_Size] = None, encoding: Optional[str] = None, max_pixels: int = 50000000
) -> npt.NDArray[np.float32]: ...
def write_sparse_csv(path: _PathLike, points: _Points) -> None: ...
def read_image(path: _PathLike, max_pixels: int = 50000000) -> _ImageU8: ...
def write_image(path: _PathLike, rgb: npt.NDArray[np.uint8], jpeg_quality: int = 95) -> None: ...
def write_color(
    path: _PathLike,
    depth: _FloatMap,
    min: Optional[float] = None,
    max: Optional[float] = None,
    colormap: str = "turbo",
    colour_bar: bool = False,
) -> Tuple[float, float]: ...
def metrics(
    pred: _FloatMap,
    gt: _FloatMap,
    ranges: Sequence[float] = (10, 5, 2),
    min_depth: float = 0.01,
) -> Dict[float, Optional[Dict[str, float]]]: ...
def stereo_sparse(
    left: npt.NDArray[np.uint8],
    right: npt.NDArray[np.uint8],
    focal: float,
    baseline: float,
    doffs: float = 0.0,
    cx: Optional[float] = None,
    cy: Optional[float] = None,
    **options: Any,
) -> Tuple[npt.NDArray[np.float32], Dict[str, Any]]: ...  # only when HAVE_OPENCV

"""OpenCV flow estimators: DIS (the default), Farneback and the contrib methods.

Every OpenCV dense flow call ``calc(I0, I1)`` returns the flow at ``I0``'s
pixels pointing into ``I1`` (``I0(p) ~ I1(p + flow(p))``), so the estimators
call it as ``calc(target, image)`` to get the flow in the target frame
(DESIGN.md conventions).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from cablekit.errors import InputError, MissingDependencyError
from cablekit.flow.base import (
    check_image_pair,
    full_valid_mask,
    opencv_threads,
    resize_flow,
    resize_image,
    scaled_size,
    to_gray,
)
from cablekit.flow.names import DIS_PRESET_NAMES
from cablekit.limits import check_threads

#: DIS preset names and their OpenCV constants.
DIS_PRESETS = dict(
    zip(
        DIS_PRESET_NAMES,
        (
            cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
            cv2.DISOPTICAL_FLOW_PRESET_FAST,
            cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
        ),
        strict=True,
    )
)

#: ``preset="auto"`` (the default): FAST up to this many pixels of flow input, ULTRAFAST above.
#: Chosen on simulated validation sequences (``benchmarks/tune_dis.py``): at the 640x360
#: board crop scaled 1.5x (~370x350 = 0.13 MP) FAST with finest scale 0 raised the
#: validation F_0.4 of MCor from 0.577 (ULTRAFAST) to 0.636 at ~2x the flow time; at the
#: 1280x720 board crop scaled 1.5x (~750x690 = 0.52 MP) that cost would drop the pipeline
#: below 15 frames/s on two cores, so larger inputs keep ULTRAFAST.
AUTO_FAST_MAX_PIXELS = 250_000


def dis_preset_for(width: int, height: int) -> str:
    """The preset ``"auto"`` picks for a ``width x height`` flow input (:data:`AUTO_FAST_MAX_PIXELS`).

    Examples
    --------
    >>> dis_preset_for(372, 351), dis_preset_for(754, 692)
    ('fast', 'ultrafast')
    """
    return "fast" if int(width) * int(height) <= AUTO_FAST_MAX_PIXELS else "ultrafast"


#: OpenCV-contrib dense flow methods (``cv2.optflow``) and whether they take colour input.
CONTRIB_METHODS = {"tvl1": False, "deepflow": False, "rlof": True}


#: Largest ``DISConfig.upscale``: the flow's time and memory grow with its square.
MAX_UPSCALE = 4.0


@dataclass(frozen=True)
class DISConfig:
    """Settings of OpenCV's DIS optical flow (Kroeger et al., ECCV 2016).

    Parameters
    ----------
    preset : {"auto", "ultrafast", "fast", "medium"}
        DIS preset; ``"auto"`` (the default) picks it by the input size, per image
        pair (:func:`dis_preset_for`: FAST for small inputs such as the board crop of
        a 640x360 image, ULTRAFAST for larger ones).
    finest_scale : int or None
        Finest pyramid level DIS refines to; 0 = full resolution (the default:
        on synthetic 14 px cables it cuts the end-point error of the stock
        ULTRAFAST preset by ~30%, see ``benchmarks/bench_flow.py``), None =
        the preset's own value (2 for ULTRAFAST and FAST, 1 for MEDIUM).
    upscale : float
        Both images are resized by this factor before flow and the flow is
        scaled back (1 = off). Helps thin cables, costs ``upscale**2`` time.
    patch_stride : int or None
        Distance between DIS patches, pixels; None = the preset's (4 for
        ULTRAFAST). 6 saves ~40% of the time for ~0.02 px more error.
    threads : int or None
        ``cv2.setNumThreads`` during the call; None leaves OpenCV's default.
    """

    preset: str = "auto"
    finest_scale: int | None = 0
    upscale: float = 1.0
    patch_stride: int | None = None
    threads: int | None = None

    def __post_init__(self) -> None:
        if self.preset != "auto" and self.preset not in DIS_PRESETS:
            raise InputError(
                f"preset: expected auto or one of {', '.join(DIS_PRESETS)}, got {self.preset!r}"
            )
        if self.finest_scale is not None and not 0 <= int(self.finest_scale) <= 10:
            raise InputError(
                f"finest_scale: expected a pyramid level 0..10 or None, got {self.finest_scale}"
            )
        if not (np.isfinite(self.upscale) and 0 < self.upscale <= MAX_UPSCALE):
            raise InputError(
                f"upscale: expected a positive factor of at most {MAX_UPSCALE:g}, got {self.upscale}"
            )
        if self.patch_stride is not None and not 1 <= int(self.patch_stride) <= 8:
            raise InputError(
                f"patch_stride: expected 1..8 pixels (the patch is 8) or None, got {self.patch_stride}"
            )
        if self.threads is not None:
            check_threads(self.threads)


class DISFlow:
    """Dense Inverse Search optical flow on grayscale images (the default estimator).

    One instance holds one OpenCV DIS object: use one instance per thread.

    Parameters
    ----------
    config : DISConfig

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> target = rng.integers(0, 255, (64, 80, 3), dtype=np.uint8)
    >>> DISFlow()(target, target).shape
    (64, 80, 2)
    """

    name = "dis"

    def __init__(self, config: DISConfig | None = None) -> None:
        self.config = config if config is not None else DISConfig()
        self._dis: dict[str, cv2.DISOpticalFlow] = {}

    def preset_for(self, width: int, height: int) -> str:
        """The preset used for a ``width x height`` input image (DIS sees it after ``upscale``)."""
        if self.config.preset == "auto":
            return dis_preset_for(*scaled_size(width, height, self.config.upscale))
        return self.config.preset

    def _engine(self, preset: str) -> cv2.DISOpticalFlow:
        """The OpenCV DIS object of a preset with this config's settings (made once)."""
        if preset not in self._dis:
            dis = cv2.DISOpticalFlow.create(DIS_PRESETS[preset])
            if self.config.finest_scale is not None:
                dis.setFinestScale(int(self.config.finest_scale))
            if self.config.patch_stride is not None:
                dis.setPatchStride(int(self.config.patch_stride))
            self._dis[preset] = dis
        return self._dis[preset]

    def __call__(
        self, target: np.ndarray, image: np.ndarray, *, index: int | None = None
    ) -> np.ndarray:
        """Flow from ``target`` to ``image``, ``(H, W, 2)`` float32 pixels, target frame."""
        target, image = check_image_pair(target, image)
        h, w = target.shape[:2]
        size = scaled_size(w, h, self.config.upscale)
        t_gray = resize_image(to_gray(target), size)
        i_gray = resize_image(to_gray(image), size)
        engine = self._engine(self.preset_for(w, h))
        with opencv_threads(self.config.threads):
            flow = engine.calc(t_gray, i_gray, None)
        return flow if size == (w, h) else resize_flow(flow, (w, h))

    def valid_mask(self, height: int, width: int) -> np.ndarray:
        return full_valid_mask(height, width)


@dataclass(frozen=True)
class FarnebackConfig:
    """Settings of ``cv2.calcOpticalFlowFarneback`` (Farneback, SCIA 2003).

    Parameters
    ----------
    pyramid_scale : float
        Scale between pyramid levels.
    levels : int
        Number of pyramid levels (5 covers motions of ~30 px at 640x480).
    window_size : int
        Averaging window, pixels; larger is smoother and more robust.
    iterations : int
        Iterations per pyramid level.
    poly_n : int
        Neighbourhood of the polynomial expansion (5 or 7).
    poly_sigma : float
        Gaussian sigma of the polynomial expansion (1.1 for poly_n 5, 1.5 for 7).
    threads : int or None
        ``cv2.setNumThreads`` during the call; None leaves OpenCV's default.
    """

    pyramid_scale: float = 0.5
    levels: int = 5
    window_size: int = 15
    iterations: int = 3
    poly_n: int = 5
    poly_sigma: float = 1.2
    threads: int | None = None

    def __post_init__(self) -> None:
        if not 0 < self.pyramid_scale < 1:
            raise InputError(f"pyramid_scale: expected 0 < scale < 1, got {self.pyramid_scale}")
        if self.levels < 1 or self.window_size < 3 or self.iterations < 1:
            raise InputError(
                "farneback: expected levels >= 1, window_size >= 3 and iterations >= 1, "
                f"got {self.levels}, {self.window_size}, {self.iterations}"
            )
        if self.poly_n not in (5, 7):
            raise InputError(f"poly_n: expected 5 or 7, got {self.poly_n}")
        if self.threads is not None:
            check_threads(self.threads)


class FarnebackFlow:
    """Farneback polynomial-expansion optical flow on grayscale images.

    Parameters
    ----------
    config : FarnebackConfig
    """

    name = "farneback"

    def __init__(self, config: FarnebackConfig | None = None) -> None:
        self.config = config if config is not None else FarnebackConfig()

    def __call__(
        self, target: np.ndarray, image: np.ndarray, *, index: int | None = None
    ) -> np.ndarray:
        """Flow from ``target`` to ``image``, ``(H, W, 2)`` float32 pixels, target frame."""
        target, image = check_image_pair(target, image)
        c = self.config
        with opencv_threads(c.threads):
            flow = cv2.calcOpticalFlowFarneback(
                to_gray(target),
                to_gray(image),
                None,
                c.pyramid_scale,
                c.levels,
                c.window_size,
                c.iterations,
                c.poly_n,
                c.poly_sigma,
                0,
            )
        return flow.astype(np.float32, copy=False)

    def valid_mask(self, height: int, width: int) -> np.ndarray:
        return full_valid_mask(height, width)


def contrib_module():
    """``cv2.optflow`` or a :class:`MissingDependencyError` saying what to install."""
    optflow = getattr(cv2, "optflow", None)
    if optflow is None:
        raise MissingDependencyError(
            "flow: the OpenCV-contrib methods (tvl1, deepflow, rlof) need cv2.optflow; "
            "install it with: pip install 'cablekit[contrib]' "
            "(opencv-contrib-python-headless replaces opencv-python-headless)"
        )
    return optflow


def create_contrib_flow(method: str):
    """The ``cv2.optflow`` DenseOpticalFlow object of a contrib method, default settings."""
    optflow = contrib_module()
    if method == "tvl1":
        return optflow.createOptFlow_DualTVL1()
    if method == "deepflow":
        return optflow.createOptFlow_DeepFlow()
    if method == "rlof":
        return optflow.createOptFlow_DenseRLOF()
    raise InputError(f"flow: expected one of {', '.join(CONTRIB_METHODS)}, got {method!r}")


class ContribFlow:
    """OpenCV-contrib dense flow: TV-L1, DeepFlow or dense RLOF (``contrib`` extra).

    Parameters
    ----------
    method : {"tvl1", "deepflow", "rlof"}
    threads : int or None
        ``cv2.setNumThreads`` during the call; None leaves OpenCV's default.

    Raises
    ------
    MissingDependencyError
        When ``cv2.optflow`` is not available.
    """

    def __init__(self, method: str, threads: int | None = None) -> None:
        if method not in CONTRIB_METHODS:
            raise InputError(f"flow: expected one of {', '.join(CONTRIB_METHODS)}, got {method!r}")
        self.name = method
        self.threads = None if threads is None else check_threads(threads)
        self._colour = CONTRIB_METHODS[method]
        self._flow = create_contrib_flow(method)

    def __call__(
        self, target: np.ndarray, image: np.ndarray, *, index: int | None = None
    ) -> np.ndarray:
        """Flow from ``target`` to ``image``, ``(H, W, 2)`` float32 pixels, target frame."""
        target, image = check_image_pair(target, image)
        if self._colour:  # dense RLOF wants 8-bit 3-channel (BGR) images
            t = cv2.cvtColor(np.ascontiguousarray(target), cv2.COLOR_RGB2BGR)
            i = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR)
        else:
            t, i = to_gray(target), to_gray(image)
        with opencv_threads(self.threads):
            flow = self._flow.calc(t, i, None)
        return np.asarray(flow, dtype=np.float32)

    def valid_mask(self, height: int, width: int) -> np.ndarray:
        return full_valid_mask(height, width)

"""PURE of Django: the image helpers the simulated robots share (OpenCV + numpy).

* **Blur filter** (seed 002 §III-A): a robot capturing views while its camera moves gets
  some frames smeared by motion. Each frame's *gradient energy* (variance of the
  Laplacian, or Tenengrad: the mean squared Sobel gradient) measures its information
  content; :class:`BlurFilter` keeps the frames at a local maximum of that energy within a
  sliding window over the capture sequence and above a floor.
* **Synthetic motion blur** for tests and scenarios: :func:`motion_blur_kernel` (a line of
  given length and direction) and :func:`motion_blur`.
* **Object boxes** as in seed 001 §4.3: Canny edges, dilated, external contours
  (Suzuki–Abe, ``cv2.findContours``) and their bounding rectangles; :func:`object_box`
  returns the largest one (or the one nearest the image centre).
* :func:`crop_png` / :func:`encode_png`: PNG bytes for a label request.

Images are ``numpy`` arrays of shape ``(height, width, 3)`` in **RGB** order (what
``mujoco.Renderer`` returns) or ``(height, width)`` grey, ``uint8``. Boxes are
``(x, y, w, h)`` in pixels, the platform's ``bbox`` format.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

Box = tuple[int, int, int, int]
"""``(x, y, w, h)`` in pixels."""

EnergyMethod = Literal["laplacian", "tenengrad"]


def to_gray(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Grey level of an RGB ``(h, w, 3)`` image; a ``(h, w)`` image is returned as is."""
    if image.ndim == 2:
        return image
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise ValueError(f"expected (h, w), (h, w, 3) or (h, w, 4), got {image.shape}")
    code = cv2.COLOR_RGB2GRAY if image.shape[2] == 3 else cv2.COLOR_RGBA2GRAY
    return np.asarray(cv2.cvtColor(np.ascontiguousarray(image), code), dtype=np.uint8)


# --- blur filter -------------------------------------------------------------------------


def gradient_energy(image: NDArray[np.uint8], method: EnergyMethod = "laplacian") -> float:
    """Gradient energy of one frame: high for sharp frames, low for blurred ones.

    Parameters
    ----------
    image : ndarray of shape (h, w) or (h, w, 3)
    method : {"laplacian", "tenengrad"}
        ``"laplacian"``: variance of the 4-neighbour Laplacian of the grey image
        (borders reflected without repeating the edge pixel);
        ``"tenengrad"``: mean of ``gx**2 + gy**2`` over 3×3 Sobel gradients.

    Returns
    -------
    float
    """
    gray = to_gray(image).astype(np.float64)
    if method == "laplacian":
        return float(cv2.Laplacian(gray, cv2.CV_64F, ksize=1).var())
    if method == "tenengrad":
        gx = cv2.Sobel(gray, cv2.CV_64F, 1, 0, ksize=3)
        gy = cv2.Sobel(gray, cv2.CV_64F, 0, 1, ksize=3)
        return float(np.mean(gx * gx + gy * gy))
    raise ValueError(f"unknown method {method!r}")


def gradient_energies(
    frames: Sequence[NDArray[np.uint8]], method: EnergyMethod = "laplacian"
) -> NDArray[np.float64]:
    """:func:`gradient_energy` of each frame, shape ``(n_frames,)``."""
    return np.array([gradient_energy(frame, method) for frame in frames], dtype=np.float64)


def sliding_max(values: NDArray[np.float64], window: int) -> NDArray[np.float64]:
    """Maximum of ``values`` over a centred window of ``window`` frames (odd, ≥ 1),
    truncated at the ends of the sequence. Shape ``(n,)`` → ``(n,)``."""
    if window < 1 or window % 2 == 0:
        raise ValueError("window must be an odd integer >= 1")
    half = window // 2
    padded = np.pad(values.astype(np.float64), half, constant_values=-np.inf)
    windows = np.lib.stride_tricks.sliding_window_view(padded, window)
    result: NDArray[np.float64] = windows.max(axis=1)
    return result


class BlurFilter:
    """Keep the frames at a local maximum of gradient energy (seed 002 §III-A).

    Frame ``i`` is kept when its energy ``e_i`` is at least ``tolerance`` times the
    largest energy within ``window`` frames centred on it (``tolerance=1`` is the strict
    local maximum; a smaller value also keeps near-equally sharp neighbours) and at least
    the floor ``max(floor, floor_ratio * m)`` where ``m`` is the median energy of those
    local maxima (a peak far weaker than the typical one is a view smeared in every
    frame). Windows never cross a group boundary: give one group per burst (e.g. per
    base position and view) and a ``window`` of at least ``2 * burst - 1`` frames so that
    each frame is compared with its whole burst.

    Parameters
    ----------
    window : int, default 5
        Odd number of consecutive frames compared.
    tolerance : float in (0, 1], default 0.6
    floor : float, default 0.0
        Absolute minimum gradient energy.
    floor_ratio : float, default 0.25
        Minimum energy relative to the median energy of the local maxima.
    method : {"laplacian", "tenengrad"}, default "laplacian"

    Attributes
    ----------
    energies_ : ndarray of shape (n_frames,)
        Energies of the last sequence passed to :meth:`fit`.
    keep_ : ndarray of bool, shape (n_frames,)
        Which frames were kept.
    """

    def __init__(
        self,
        window: int = 5,
        tolerance: float = 0.6,
        floor: float = 0.0,
        floor_ratio: float = 0.25,
        method: EnergyMethod = "laplacian",
    ) -> None:
        self.window = window
        self.tolerance = tolerance
        self.floor = floor
        self.floor_ratio = floor_ratio
        self.method = method

    def fit(
        self,
        frames: Sequence[NDArray[np.uint8]],
        groups: Sequence[int] | NDArray[np.int_] | None = None,
    ) -> BlurFilter:
        """Measure ``frames`` (a capture sequence, in capture order) and decide.

        Parameters
        ----------
        frames : sequence of n images
        groups : array-like of int, shape (n,), optional
            Group id per frame; consecutive frames of one group form a window run.
        """
        self.energies_ = gradient_energies(frames, self.method)
        self.keep_ = self.select(self.energies_, groups)
        return self

    def select(
        self,
        energies: NDArray[np.float64],
        groups: Sequence[int] | NDArray[np.int_] | None = None,
    ) -> NDArray[np.bool_]:
        """The keep mask for precomputed ``energies`` of shape ``(n,)``."""
        if not 0.0 < self.tolerance <= 1.0:
            raise ValueError("tolerance must be in (0, 1]")
        energies = np.asarray(energies, dtype=np.float64)
        if energies.size == 0:
            return np.zeros(0, dtype=bool)
        group_ids = (
            np.zeros(energies.size, dtype=np.int64)
            if groups is None
            else np.asarray(groups, dtype=np.int64)
        )
        if group_ids.shape != energies.shape:
            raise ValueError("groups must have one entry per frame")
        local_max = np.empty_like(energies)
        # runs of equal group id (a group split in two runs gets two windows)
        starts = np.flatnonzero(np.r_[True, group_ids[1:] != group_ids[:-1]])
        ends = np.r_[starts[1:], energies.size]
        for start, end in zip(starts, ends, strict=True):
            local_max[start:end] = sliding_max(energies[start:end], self.window)
        peaks = energies >= self.tolerance * local_max
        floor = max(self.floor, self.floor_ratio * float(np.median(energies[peaks])))
        keep: NDArray[np.bool_] = peaks & (energies >= floor)
        return keep

    def filter(
        self,
        frames: Sequence[NDArray[np.uint8]],
        groups: Sequence[int] | NDArray[np.int_] | None = None,
    ) -> list[int]:
        """Indices of the kept frames, in capture order."""
        return [int(i) for i in np.flatnonzero(self.fit(frames, groups).keep_)]


# --- synthetic motion blur ---------------------------------------------------------------


def motion_blur_kernel(length: int, angle_deg: float = 0.0) -> NDArray[np.float32]:
    """A normalised line kernel: the smear of a camera moving ``length`` pixels along
    direction ``angle_deg`` (0 = to the right, counter-clockwise in image coordinates).

    Returns
    -------
    ndarray of shape (k, k), float32, sums to 1, with ``k = length`` rounded up to odd.
    """
    if length < 1:
        raise ValueError("length must be >= 1")
    size = length + (1 - length % 2)
    centre = (size - 1) / 2.0
    t = np.linspace(-(length - 1) / 2.0, (length - 1) / 2.0, 8 * length + 1)
    angle = np.deg2rad(angle_deg)
    xs = centre + t * np.cos(angle)
    ys = centre - t * np.sin(angle)
    # bilinear splatting of samples along the segment
    x0 = np.floor(xs).astype(int)
    y0 = np.floor(ys).astype(int)
    fx = xs - x0
    fy = ys - y0
    kernel = np.zeros((size + 1, size + 1), dtype=np.float64)
    np.add.at(kernel, (y0, x0), (1 - fx) * (1 - fy))
    np.add.at(kernel, (y0, x0 + 1), fx * (1 - fy))
    np.add.at(kernel, (y0 + 1, x0), (1 - fx) * fy)
    np.add.at(kernel, (y0 + 1, x0 + 1), fx * fy)
    kernel = kernel[:size, :size]
    result: NDArray[np.float32] = (kernel / kernel.sum()).astype(np.float32)
    return result


def motion_blur(image: NDArray[np.uint8], length: int, angle_deg: float = 0.0) -> NDArray[np.uint8]:
    """``image`` smeared by :func:`motion_blur_kernel` (borders reflected); same shape."""
    kernel = motion_blur_kernel(length, angle_deg)
    blurred = cv2.filter2D(np.ascontiguousarray(image), -1, kernel, borderType=cv2.BORDER_REFLECT)
    return np.asarray(blurred, dtype=np.uint8)


# --- object boxes ------------------------------------------------------------------------


def object_boxes(
    image: NDArray[np.uint8],
    *,
    low: int = 40,
    high: int = 120,
    dilate: int = 2,
    min_area: int = 16,
) -> list[Box]:
    """Bounding boxes of the closed outlines in ``image``, largest enclosed area first.

    Canny edges (hysteresis thresholds ``low``/``high``), dilated ``dilate`` times with a
    3×3 kernel to close small gaps, then the external contours and their bounding
    rectangles (seed 001 §4.3). Outlines enclosing less than ``min_area`` pixels are
    dropped.
    """
    gray = cv2.GaussianBlur(to_gray(image), (3, 3), 0)
    edges = cv2.Canny(gray, low, high)
    if dilate:
        edges = cv2.dilate(edges, np.ones((3, 3), np.uint8), iterations=dilate)
    contours, _ = cv2.findContours(edges, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    scored: list[tuple[float, Box]] = []
    for contour in contours:
        area = float(cv2.contourArea(contour))
        x, y, w, h = (int(v) for v in cv2.boundingRect(contour))
        if area < min_area:
            continue
        # the dilation grew each outline by `dilate` pixels on every side: undo it
        grow = min(dilate, (w - 1) // 2, (h - 1) // 2)
        x, y, w, h = x + grow, y + grow, w - 2 * grow, h - 2 * grow
        scored.append((area, (x, y, w, h)))
    scored.sort(key=lambda item: (-item[0], -item[1][2] * item[1][3]))
    return [box for _, box in scored]


def object_box(
    image: NDArray[np.uint8],
    *,
    prefer: Literal["largest", "center"] = "largest",
    **canny: int,
) -> Box | None:
    """The object's box: the largest outline, or (``prefer="center"``) the outline whose
    box centre is nearest the image centre (seed 001 §4.3's target rule). ``None`` when
    the image shows no outline. ``canny`` is passed on to :func:`object_boxes`."""
    boxes = object_boxes(image, **canny)
    if not boxes:
        return None
    if prefer == "largest":
        return boxes[0]
    if prefer != "center":
        raise ValueError(f"unknown prefer {prefer!r}")
    height, width = image.shape[:2]
    centres = np.array([(x + w / 2.0, y + h / 2.0) for x, y, w, h in boxes])
    distance = np.hypot(centres[:, 0] - width / 2.0, centres[:, 1] - height / 2.0)
    return boxes[int(np.argmin(distance))]


def pad_box(box: Box, pad: int, width: int, height: int) -> Box:
    """``box`` grown by ``pad`` pixels on each side, clipped to a ``width × height`` image."""
    x, y, w, h = box
    x0, y0 = max(0, x - pad), max(0, y - pad)
    x1, y1 = min(width, x + w + pad), min(height, y + h + pad)
    return (x0, y0, max(1, x1 - x0), max(1, y1 - y0))


# --- PNG bytes ---------------------------------------------------------------------------


def encode_png(image: NDArray[np.uint8]) -> bytes:
    """PNG bytes of an RGB ``(h, w, 3)`` or grey ``(h, w)`` image."""
    array = np.ascontiguousarray(image)
    if array.ndim == 3:
        array = np.asarray(cv2.cvtColor(array, cv2.COLOR_RGB2BGR), dtype=np.uint8)
    ok, buffer = cv2.imencode(".png", array)
    if not ok:  # pragma: no cover - OpenCV always encodes uint8 arrays
        raise ValueError("could not encode the image as PNG")
    return bytes(buffer.tobytes())


def decode_png(data: bytes) -> NDArray[np.uint8]:
    """The RGB (or grey) array of PNG bytes made by :func:`encode_png`."""
    array = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if array is None:
        raise ValueError("not an image")
    if array.ndim == 3:
        array = cv2.cvtColor(array, cv2.COLOR_BGR2RGB)
    return np.asarray(array, dtype=np.uint8)


def crop_png(image: NDArray[np.uint8], box: Box, pad: int = 0) -> bytes:
    """PNG bytes of ``image`` cut to ``box`` (grown by ``pad`` pixels, clipped)."""
    height, width = image.shape[:2]
    x, y, w, h = pad_box(box, pad, width, height)
    return encode_png(image[y : y + h, x : x + w])


# --- offscreen rendering check -----------------------------------------------------------


@functools.cache
def renderer_unavailable_reason() -> str | None:
    """``None`` when MuJoCo can render offscreen here, else why not (for ``pytest.skip``).

    Set ``MUJOCO_GL`` (``egl`` by default in the scene modules) before the first import
    of ``mujoco``.
    """
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco

        model = mujoco.MjModel.from_xml_string(
            "<mujoco><worldbody><geom type='sphere' size='0.1'/></worldbody></mujoco>"
        )
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        with mujoco.Renderer(model, 8, 8) as renderer:
            renderer.update_scene(data)
            renderer.render()
    except Exception as error:  # noqa: BLE001 - any GL failure means "cannot render"
        backend = os.environ.get("MUJOCO_GL", "")
        return f"no offscreen OpenGL renderer (MUJOCO_GL={backend}): {error}"
    return None

"""The robots' image helpers: blur filter, synthetic motion blur, contour boxes, crops."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from robots.sim.vision import (  # noqa: E402
    BlurFilter,
    crop_png,
    decode_png,
    gradient_energy,
    motion_blur,
    motion_blur_kernel,
    object_box,
    object_boxes,
    renderer_unavailable_reason,
    sliding_max,
)


def textured_scene(rng: np.random.Generator, size=(120, 160)) -> np.ndarray:
    """A cluttered RGB view: a shaded background with random filled shapes."""
    height, width = size
    image = np.zeros((height, width, 3), np.uint8)
    image[:] = rng.integers(60, 200, 3)
    image += np.linspace(0, 40, width, dtype=np.uint8)[None, :, None]
    for _ in range(25):
        colour = tuple(int(c) for c in rng.integers(0, 256, 3))
        x, y = int(rng.integers(0, width)), int(rng.integers(0, height))
        if rng.random() < 0.5:
            cv2.circle(image, (x, y), int(rng.integers(3, 14)), colour, -1)
        else:
            w, h = rng.integers(4, 30, 2)
            cv2.rectangle(image, (x, y), (x + int(w), y + int(h)), colour, -1)
    return image


def capture_sequence(seed: int, views: int = 8, burst: int = 4):
    """Frames as a moving camera would take them: per view a burst in which one frame is
    sharp and the others are smeared by camera motion of random length and direction."""
    rng = np.random.default_rng(seed)
    frames, groups, sharp = [], [], []
    for view in range(views):
        scene = textured_scene(rng)
        sharp_at = int(rng.integers(0, burst))
        for k in range(burst):
            shifted = np.roll(scene, int(rng.integers(-2, 3)), axis=1)
            if k == sharp_at:
                frames.append(shifted)
                sharp.append(len(frames) - 1)
            else:
                length = int(rng.integers(7, 16))
                frames.append(motion_blur(shifted, length, float(rng.uniform(0, 180))))
            groups.append(view)
    return frames, np.array(groups), sharp


# --- gradient energy ---------------------------------------------------------------------


def laplacian_variance_reference(gray: np.ndarray) -> float:
    """4-neighbour Laplacian with reflect-101 borders, written out."""
    g = np.pad(gray.astype(np.float64), 1, mode="reflect")
    lap = g[:-2, 1:-1] + g[2:, 1:-1] + g[1:-1, :-2] + g[1:-1, 2:] - 4 * g[1:-1, 1:-1]
    return float(lap.var())


def tenengrad_reference(gray: np.ndarray) -> float:
    g = np.pad(gray.astype(np.float64), 1, mode="reflect")
    total = 0.0
    height, width = gray.shape
    for y in range(height):
        for x in range(width):
            win = g[y : y + 3, x : x + 3]
            gx = (win[:, 2] - win[:, 0]) @ np.array([1.0, 2.0, 1.0])
            gy = (win[2, :] - win[0, :]) @ np.array([1.0, 2.0, 1.0])
            total += gx * gx + gy * gy
    return total / (height * width)


def test_gradient_energy_matches_the_written_out_definitions():
    rng = np.random.default_rng(1)
    gray = cv2.cvtColor(textured_scene(rng, (30, 40)), cv2.COLOR_RGB2GRAY)
    assert gradient_energy(gray) == pytest.approx(laplacian_variance_reference(gray), rel=1e-9)
    assert gradient_energy(gray, "tenengrad") == pytest.approx(tenengrad_reference(gray), rel=1e-9)


@pytest.mark.parametrize("method", ["laplacian", "tenengrad"])
def test_more_motion_means_less_gradient_energy(method):
    scene = textured_scene(np.random.default_rng(2))
    energies = [gradient_energy(scene, method)] + [
        gradient_energy(motion_blur(scene, length, 30.0), method) for length in (3, 7, 13, 21)
    ]
    assert all(a > b for a, b in zip(energies, energies[1:], strict=False))


# --- blur filter -------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["laplacian", "tenengrad"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_blur_filter_keeps_the_sharp_frame_of_each_burst_and_drops_the_smeared(seed, method):
    frames, groups, sharp = capture_sequence(seed)
    kept = BlurFilter(window=7, method=method).filter(frames, groups)
    assert kept == sharp


def test_blur_filter_without_groups_uses_the_sliding_window_over_the_sequence():
    rng = np.random.default_rng(3)
    frames, truth = [], []
    for _ in range(6):  # each view: blurred, sharp, blurred (the camera settles, then moves)
        scene = textured_scene(rng)
        frames += [motion_blur(scene, 9, 0.0), scene, motion_blur(scene, 11, 90.0)]
        truth.append(len(frames) - 2)
    assert BlurFilter(window=3).filter(frames) == truth


def test_a_view_that_is_blurred_in_every_frame_falls_below_the_floor():
    frames, groups, sharp = capture_sequence(4, views=6)
    rng = np.random.default_rng(5)
    smeared = textured_scene(rng)
    frames += [motion_blur(smeared, 25, a) for a in (0.0, 45.0, 90.0)]
    groups = np.r_[groups, [99, 99, 99]]
    kept = BlurFilter(window=7, floor_ratio=0.25).filter(frames, groups)
    assert kept == sharp
    # with no floor the best of the smeared burst is a local maximum and survives
    loose = BlurFilter(window=7, floor_ratio=0.0).filter(frames, groups)
    assert set(loose) - set(sharp) and set(loose) - set(sharp) <= {
        len(frames) - 3,
        len(frames) - 2,
        len(frames) - 1,
    }


def keep_reference(energies, window, tolerance, floor, groups):
    half = window // 2
    peaks = []
    for i, e in enumerate(energies):
        lo = i
        while lo > 0 and groups[lo - 1] == groups[i] and i - lo < half:
            lo -= 1
        hi = i
        while hi < len(energies) - 1 and groups[hi + 1] == groups[i] and hi - i < half:
            hi += 1
        peaks.append(e >= tolerance * max(energies[lo : hi + 1]))
    floor = max(floor[0], floor[1] * float(np.median(energies[peaks])))
    return np.array([p and e >= floor for p, e in zip(peaks, energies, strict=True)])


@pytest.mark.parametrize("seed", range(5))
def test_keep_mask_matches_a_loop_reference(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 60))
    energies = rng.gamma(2.0, 50.0, n)
    groups = np.sort(rng.integers(0, 6, n))
    window = int(rng.choice([1, 3, 5, 7]))
    tolerance = float(rng.uniform(0.3, 1.0))
    blur_filter = BlurFilter(window=window, tolerance=tolerance, floor=20.0, floor_ratio=0.2)
    expected = keep_reference(energies, window, tolerance, (20.0, 0.2), groups)
    np.testing.assert_array_equal(blur_filter.select(energies, groups), expected)


def test_sliding_max_and_its_arguments():
    values = np.array([1.0, 5.0, 2.0, 0.0, 3.0])
    np.testing.assert_array_equal(sliding_max(values, 3), [5, 5, 5, 3, 3])
    np.testing.assert_array_equal(sliding_max(values, 1), values)
    with pytest.raises(ValueError):
        sliding_max(values, 2)
    with pytest.raises(ValueError):
        BlurFilter(tolerance=0.0).select(values)
    with pytest.raises(ValueError):
        BlurFilter().select(values, groups=[0, 1])
    assert BlurFilter().select(np.zeros(0)).shape == (0,)


# --- motion blur -------------------------------------------------------------------------


@pytest.mark.parametrize("length, angle", [(1, 0.0), (6, 0.0), (9, 33.0), (15, 90.0)])
def test_motion_blur_kernel_is_a_normalised_line(length, angle):
    kernel = motion_blur_kernel(length, angle)
    assert kernel.shape[0] == kernel.shape[1] and kernel.shape[0] % 2 == 1
    assert kernel.sum() == pytest.approx(1.0, abs=1e-6)
    # the mass lies along the direction: second moments are largest along it
    ys, xs = np.indices(kernel.shape) - (kernel.shape[0] - 1) / 2
    direction = np.array([np.cos(np.deg2rad(angle)), -np.sin(np.deg2rad(angle))])
    along = (kernel * (xs * direction[0] + ys * direction[1]) ** 2).sum()
    across = (kernel * (xs * direction[1] - ys * direction[0]) ** 2).sum()
    assert along >= across
    if length > 1:
        assert along > 4 * across


def test_motion_blur_smears_across_stripes_only_when_moving_across_them():
    stripes = np.zeros((60, 60, 3), np.uint8)
    stripes[::6] = 255  # horizontal lines
    along = motion_blur(stripes, 9, 0.0)  # camera moving along the lines
    across = motion_blur(stripes, 9, 90.0)
    assert np.abs(along.astype(int) - stripes).max() <= 1
    assert np.abs(across.astype(int) - stripes).max() > 100
    with pytest.raises(ValueError):
        motion_blur_kernel(0)


# --- boxes and crops ---------------------------------------------------------------------


def drawn_object(seed: int):
    """A plain table with one large object (an ellipse or polygon) and small crumbs;
    returns the image and the object's true box from its mask."""
    rng = np.random.default_rng(seed)
    image = np.full((160, 200, 3), rng.integers(150, 220), np.uint8)
    mask = np.zeros(image.shape[:2], np.uint8)
    centre = (int(rng.integers(60, 140)), int(rng.integers(50, 110)))
    if seed % 2:
        axes = (int(rng.integers(20, 45)), int(rng.integers(15, 35)))
        cv2.ellipse(mask, centre, axes, float(rng.uniform(0, 180)), 0, 360, 255, -1)
    else:
        points = centre + rng.integers(-40, 40, (6, 2))
        cv2.fillPoly(mask, [cv2.convexHull(points.astype(np.int32))], 255)
    colour = rng.integers(0, 100, 3).astype(np.uint8)
    image[mask > 0] = colour
    for _ in range(5):  # crumbs
        x, y = int(rng.integers(5, 195)), int(rng.integers(5, 155))
        cv2.circle(image, (x, y), 2, (30, 30, 30), -1)
    ys, xs = np.nonzero(mask)
    truth = (int(xs.min()), int(ys.min()), int(np.ptp(xs) + 1), int(np.ptp(ys) + 1))
    return image, truth


@pytest.mark.parametrize("seed", range(6))
def test_contour_box_finds_the_drawn_objects_box(seed):
    image, truth = drawn_object(seed)
    box = object_box(image)
    assert box is not None
    assert np.abs(np.array(box) - np.array(truth)).max() <= 2


def test_center_preference_picks_the_object_nearest_the_middle():
    image = np.full((120, 160, 3), 200, np.uint8)
    cv2.rectangle(image, (2, 2), (60, 70), (20, 20, 120), -1)  # big, in a corner
    cv2.rectangle(image, (70, 50), (90, 70), (120, 20, 20), -1)  # small, central
    assert object_box(image)[2] > 50
    x, y, w, h = object_box(image, prefer="center")
    assert (abs(x - 70) <= 2, abs(y - 50) <= 2, abs(w - 21) <= 2, abs(h - 21) <= 2) == (True,) * 4
    assert len(object_boxes(image)) == 2
    assert object_box(np.full((50, 50, 3), 128, np.uint8)) is None


def test_crop_png_is_the_box_of_the_image_in_rgb():
    image, truth = drawn_object(1)
    image[0:5, 0:5] = (255, 0, 0)  # red, so a channel swap would show
    data = crop_png(image, (0, 0, 40, 30))
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    np.testing.assert_array_equal(decode_png(data), image[0:30, 0:40])
    padded = decode_png(crop_png(image, truth, pad=5))
    assert padded.shape[:2] == (truth[3] + 10, truth[2] + 10)


# --- rendered frames ---------------------------------------------------------------------


def test_blur_filter_on_rendered_frames_of_the_bottle_scene():
    reason = renderer_unavailable_reason()
    if reason:
        pytest.skip(reason)
    from robots.sim.bottles import make_bottle_scene

    scene = make_bottle_scene(8, random_state=0, render_size=(120, 160))
    try:
        views = [scene.render(lookat=scene.position(b) + [0, 0, 0.08]) for b in scene.bottles[:4]]
    finally:
        scene.close()
    frames, groups, sharp = [], [], []
    for v, view in enumerate(views):
        frames += [motion_blur(view, 9, 20.0 * v), view, motion_blur(view, 13, 90.0)]
        groups += [v] * 3
        sharp.append(len(frames) - 2)
    assert BlurFilter(window=3).filter(frames, groups) == sharp

"""The bottle sorter: confident bottles at once, unsure ones asked, sorted when answered."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from robots.sim.bottles import (  # noqa: E402
    CLASSES,
    KINDS,
    BottleSorter,
    Detector,
    SimulatedCrowd,
    Viewing,
    compare_with_and_without_people,
    make_bottle_scene,
    platform_callbacks,
    viewing_conditions,
)
from robots.sim.vision import decode_png, renderer_unavailable_reason  # noqa: E402


def needs_renderer():
    reason = renderer_unavailable_reason()
    if reason:
        pytest.skip(reason)


class ScriptedDetector:
    """Gives the listed (class, confidence) for the bottles in scene order."""

    def __init__(self, script):
        self.script = list(script)

    def detect(self, true_class, view):
        return self.script.pop(0)


class DelayedTruth:
    """A fake platform: each request is answered with the bottle's true class once the
    robot's clock has moved ``delay`` seconds past the request."""

    def __init__(self, robot, delay):
        self.robot, self.delay, self.requests, self.answers = robot, delay, [], {}
        robot.ask, robot.poll = self.ask, self.poll

    def ask(self, image_png, box):
        truth = self.robot.current_truth
        self.requests.append((image_png, box, truth))
        self.answers[len(self.requests)] = (self.robot.now + self.delay, truth)
        return len(self.requests)

    def poll(self, ticket):
        due, label = self.answers[ticket]
        return label if self.robot.now >= due else None


TABLE = (0.62, 0.6, 0.56)


def hue_match(pixels, rgb):
    """Cosine between each pixel's colour and ``rgb`` (shading changes brightness only)."""
    rgb = np.asarray(rgb, float)
    return pixels @ rgb / (np.linalg.norm(pixels, axis=1) * np.linalg.norm(rgb))


def wrong(kind):
    return CLASSES[(CLASSES.index(kind) + 1) % len(CLASSES)]


# --- the detector ------------------------------------------------------------------------


def test_detector_is_surer_and_more_often_right_in_good_viewing_conditions():
    good = Viewing(distance=0.8, light=1.0, occlusion=0.0)
    bad = Viewing(distance=1.3, light=0.45, occlusion=0.6)
    detector = Detector(random_state=0)
    assert detector.quality(good) > detector.quality(bad)
    runs = {
        name: [detector.detect("glass", view) for _ in range(400)]
        for name, view in (("good", good), ("bad", bad))
    }
    accuracy = {k: np.mean([c == "glass" for c, _ in v]) for k, v in runs.items()}
    confidence = {k: np.mean([p for _, p in v]) for k, v in runs.items()}
    assert accuracy["good"] > accuracy["bad"] and confidence["good"] > confidence["bad"]
    # confident detections are the ones to trust
    pairs = runs["good"] + runs["bad"]
    sure = [c == "glass" for c, p in pairs if p >= 0.9]
    unsure = [c == "glass" for c, p in pairs if p < 0.9]
    assert np.mean(sure) > 0.9 and np.mean(sure) > np.mean(unsure) + 0.2


def test_detector_is_seeded():
    view = Viewing(1.0, 0.6, 0.2)
    first = [Detector(random_state=7).detect("can", view) for _ in range(3)]
    assert first[0] == first[1] == first[2]


def test_bottles_behind_others_are_occluded_and_the_spot_lights_the_middle():
    scene = make_bottle_scene(8, random_state=0)
    views = viewing_conditions(scene)
    # rows are 0.15 m apart along the camera's view: back rows are hidden more
    front, back = views[:4], views[4:]
    assert max(v.occlusion for v in front) == 0.0
    assert np.mean([v.occlusion for v in back]) > 0.0
    assert all(b.distance > f.distance for f, b in zip(front, back, strict=True))
    assert all(0.0 < v.light <= 1.0 for v in views)


# --- sorting -----------------------------------------------------------------------------


def test_confident_bottles_are_sorted_into_their_bins_by_physics():
    kinds = ["glass", "plastic", "can", "glass", "can", "plastic"]
    scene = make_bottle_scene(6, classes=kinds, random_state=1)
    sorter = BottleSorter(scene, ScriptedDetector([(k, 0.97) for k in kinds]))
    report = sorter.run()
    assert report.accuracy == 1.0
    assert [scene.bin_of(b) for b in scene.bottles] == kinds
    # it took time: every pick is a motion at finite speed, one after the other
    times = [r.sorted_at for r in report.records]
    assert all(0 < a < b for a, b in zip(times, times[1:], strict=False))
    assert report.n_asked == 0 and report.renders == 0


def test_a_bottle_carried_to_the_wrong_bin_lands_in_the_wrong_bin():
    kinds = ["glass", "can"]
    scene = make_bottle_scene(2, classes=kinds, random_state=2)
    script = [("plastic", 0.99), ("can", 0.95)]  # confidently wrong about the first
    report = BottleSorter(scene, ScriptedDetector(script)).run()
    assert [r.landed_in for r in report.records] == ["plastic", "can"]
    assert report.accuracy == 0.5


def test_sorter_asks_only_below_90_percent_and_sorts_correctly_once_labels_arrive():
    needs_renderer()
    kinds = ["glass", "can", "plastic", "glass", "plastic", "can"]
    confidences = [0.95, 0.5, 0.9, 0.89, 0.99, 0.7]
    scene = make_bottle_scene(6, classes=kinds, random_state=3)
    script = [(k if c >= 0.9 else wrong(k), c) for k, c in zip(kinds, confidences, strict=True)]
    sorter = BottleSorter(scene, ScriptedDetector(script))
    crowd = DelayedTruth(sorter, delay=4.0)
    report = sorter.run()
    unsure = [i for i, c in enumerate(confidences) if c < 0.9]
    assert [truth for _, _, truth in crowd.requests] == [kinds[i] for i in unsure]
    assert [i for i, r in enumerate(report.records) if r.asked_at is not None] == unsure
    # the detector was wrong about every unsure bottle; the answers put them right
    assert report.accuracy == 1.0
    assert [scene.bin_of(b) for b in scene.bottles] == kinds
    for i in unsure:
        record = report.records[i]
        assert record.source == "crowd" and record.label == kinds[i]
        assert record.answered_at - record.asked_at >= 4.0
        assert record.sorted_at > record.answered_at
    # it kept sorting the confident ones meanwhile
    first_answer = min(report.records[i].answered_at for i in unsure)
    assert any(report.records[i].sorted_at < first_answer for i in range(6) if i not in unsure)
    # the label request: a PNG render and a box inside it that holds the bottle (what
    # is visible of it: a bottle mostly hidden behind another gets a small box)
    views = viewing_conditions(make_bottle_scene(6, classes=kinds, random_state=3))
    for i, (image_png, (x, y, w, h), truth) in zip(unsure, crowd.requests, strict=True):
        image = decode_png(image_png)
        assert image.ndim == 3 and x >= 0 and y >= 0
        assert x + w <= image.shape[1] and y + h <= image.shape[0]
        assert 10 < w < image.shape[1] / 2 and h > 10
        if views[i].occlusion < 0.5:  # most of the box shows the bottle's colour
            inside = image[y : y + h, x : x + w].reshape(-1, 3).astype(float) + 1.0
            assert (
                hue_match(inside, KINDS[truth].rgba[:3]) > hue_match(inside, TABLE)
            ).mean() > 0.25


def test_guessing_sorts_unsure_bottles_by_the_detectors_class():
    kinds = ["glass", "can", "plastic"]
    scene = make_bottle_scene(3, classes=kinds, random_state=4)
    script = [("glass", 0.95), ("plastic", 0.6), ("plastic", 0.7)]
    report = BottleSorter(scene, ScriptedDetector(script)).run()
    assert report.mode == "guess"
    assert [r.source for r in report.records] == ["detector", "guess", "guess"]
    assert [r.landed_in for r in report.records] == ["glass", "plastic", "plastic"]
    assert report.accuracy == pytest.approx(2 / 3)


def test_an_unanswered_request_is_guessed_after_max_wait():
    needs_renderer()
    scene = make_bottle_scene(2, classes=["can", "glass"], random_state=5)
    sorter = BottleSorter(
        scene,
        ScriptedDetector([("can", 0.4), ("glass", 0.95)]),
        ask=lambda image, box: "t",
        poll=lambda ticket: None,
        max_wait=3.0,
    )
    report = sorter.run()
    assert report.records[0].source == "guess" and report.records[0].landed_in == "can"
    assert report.records[0].sorted_at > 3.0
    with pytest.raises(ValueError):
        BottleSorter(scene, ask=lambda image, box: "t")


def test_with_people_the_unsure_bottles_are_sorted_better():
    needs_renderer()
    results = [
        compare_with_and_without_people(8, random_state=seed, mean_delay=10.0, crowd_accuracy=1.0)
        for seed in (3, 5)
    ]
    for result in results:
        assert result["ask"]["asked"] == 8 - result["ask"]["confident"]
        assert result["ask"]["accuracy"] >= result["guess"]["accuracy"]
        assert result["ask"]["mean_label_wait_s"] >= 5.0  # the crowd's minimum delay
    assert sum(r["ask"]["accuracy"] for r in results) > sum(r["guess"]["accuracy"] for r in results)


def test_simulated_crowd_needs_an_asking_robot():
    crowd = SimulatedCrowd()
    with pytest.raises(RuntimeError):
        crowd.ask(b"", (0, 0, 1, 1))


class FakeClient:
    """Records what the SDK would send; accepts each request on the second look."""

    def __init__(self):
        self.sent, self.looks = [], {}

    def request_label(self, **fields):
        fields["image"] = fields["image"].read()
        self.sent.append(fields)
        return {"id": len(self.sent), "status": "request"}

    def label(self, label_id):
        self.looks[label_id] = self.looks.get(label_id, 0) + 1
        if self.looks[label_id] < 2:
            return {"id": label_id, "status": "request", "attribute": None}
        return {"id": label_id, "status": "accepted", "attribute": "can"}


def test_platform_callbacks_post_the_png_and_box_and_read_the_accepted_attribute():
    client = FakeClient()
    ask, poll = platform_callbacks(client, "bottle kind", min_matches=3)
    ticket = ask(b"\x89PNG...", (1, 2, 30, 40))
    assert client.sent == [
        {
            "attribute_group": "bottle kind",
            "bbox": [1, 2, 30, 40],
            "image": b"\x89PNG...",
            "min_matches": 3,
        }
    ]
    assert poll(ticket) is None
    assert poll(ticket) == "can"

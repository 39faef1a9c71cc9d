"""The stiffness-aware gripper: the force of the label decides crush, slip or lift."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from robots.sim.gripper import (  # noqa: E402
    FORCES,
    MATERIALS,
    STIFFNESS,
    StiffnessGripper,
    grip_report,
    make_gripper_scene,
)
from robots.sim.vision import decode_png, renderer_unavailable_reason  # noqa: E402


@pytest.fixture(scope="module")
def scene():
    scene = make_gripper_scene(STIFFNESS)
    yield scene
    scene.close()


def obj_of(scene, stiffness):
    return next(o for o in scene.objects if o.stiffness == stiffness)


def needs_renderer():
    reason = renderer_unavailable_reason()
    if reason:
        pytest.skip(reason)


def test_soft_object_under_hard_object_force_is_crushed(scene):
    soft = obj_of(scene, "soft")
    outcome = StiffnessGripper(scene).grip(soft, "hard")
    assert outcome.outcome == "crushed"
    assert outcome.max_deformation > MATERIALS["soft"].crush
    # the squeeze is physics: close to force / stiffness, not a table lookup
    assert outcome.max_deformation == pytest.approx(
        min(FORCES["hard"] / MATERIALS["soft"].stiffness, 0.03), rel=0.25
    )


def test_soft_object_with_its_own_force_lifts_cleanly(scene):
    soft = obj_of(scene, "soft")
    outcome = StiffnessGripper(scene).grip(soft, "soft")
    assert outcome.outcome == "lifted"
    assert outcome.max_deformation < MATERIALS["soft"].crush
    assert outcome.lift_height == pytest.approx(0.12, abs=0.01)


def test_hard_object_with_soft_force_slips_when_lifted(scene):
    hard = obj_of(scene, "hard")
    outcome = StiffnessGripper(scene).grip(hard, "soft")
    assert outcome.outcome == "slipped"
    assert outcome.lift_height < 0.02  # it stayed on the table
    assert outcome.max_deformation < MATERIALS["hard"].crush


@pytest.mark.parametrize("stiffness", STIFFNESS)
def test_the_right_label_lifts_every_kind_and_the_others_do_not(scene, stiffness):
    gripper = StiffnessGripper(scene)
    obj = obj_of(scene, stiffness)
    outcomes = {label: gripper.grip(obj, label).outcome for label in STIFFNESS}
    assert outcomes[stiffness] == "lifted"
    weaker = STIFFNESS[: STIFFNESS.index(stiffness)]
    stronger = STIFFNESS[STIFFNESS.index(stiffness) + 1 :]
    assert all(outcomes[label] == "slipped" for label in weaker)
    assert all(outcomes[label] == "crushed" for label in stronger)


def test_deformation_grows_with_the_force(scene):
    medium = obj_of(scene, "medium")
    forces = [1.0, 3.0, 6.0]
    gripper = StiffnessGripper(scene, forces={f"f{f}": f for f in forces})
    squeezes = [gripper.grip(medium, f"f{f}").max_deformation for f in forces]
    assert squeezes[0] < squeezes[1] < squeezes[2]


def test_a_grip_leaves_the_scene_as_it_found_it(scene):
    before = scene.data.qpos.copy()
    StiffnessGripper(scene).grip(obj_of(scene, "medium"), "hard")
    np.testing.assert_allclose(scene.data.qpos, before)
    with pytest.raises(ValueError):
        StiffnessGripper(scene).grip(obj_of(scene, "medium"), "squishy")


class DelayedTruth:
    """A fake platform: answers each request with the object's true stiffness once the
    robot's clock has moved ``delay`` seconds past the request."""

    def __init__(self, robot, delay):
        self.robot, self.delay, self.requests, self.answers = robot, delay, [], {}
        robot.ask, robot.poll = self.ask, self.poll

    def ask(self, image_png, box):
        self.requests.append((image_png, box, self.robot.current_truth))
        self.answers[len(self.requests)] = (self.robot.now + self.delay, self.robot.current_truth)
        return len(self.requests)

    def poll(self, ticket):
        due, label = self.answers[ticket]
        return label if self.robot.now >= due else None


def test_unknown_objects_are_asked_about_with_a_box_and_gripped_with_the_answer(scene):
    needs_renderer()
    gripper = StiffnessGripper(scene)
    gripper.known["object0"] = scene.objects[0].stiffness
    crowd = DelayedTruth(gripper, delay=10.0)
    outcomes = gripper.handle(scene.objects)
    assert [truth for _, _, truth in crowd.requests] == [o.stiffness for o in scene.objects[1:]]
    for image_png, box, _ in crowd.requests:
        image = decode_png(image_png)
        x, y, w, h = box
        assert x >= 0 and y >= 0 and x + w <= image.shape[1] and y + h <= image.shape[0]
        # the box holds the object: its middle is not the bare white table
        middle = image[y + h // 2, x + w // 2].astype(int)
        assert np.abs(middle - 237).max() > 20
    sources = {o.object: o.source for o in outcomes}
    assert sources == {"object0": "known", "object1": "crowd", "object2": "crowd"}
    assert all(o.outcome == "lifted" for o in outcomes)
    assert gripper.known == {o.name: o.stiffness for o in scene.objects}
    assert gripper.clock >= 10.0  # it waited for the answers


def test_without_people_unknown_objects_get_the_guess(scene):
    outcomes = StiffnessGripper(scene).handle(scene.objects)
    assert {o.source for o in outcomes} == {"guess"}
    assert {o.label for o in outcomes} == {"medium"}
    by_truth = {o.truth: o.outcome for o in outcomes}
    assert by_truth == {"soft": "crushed", "medium": "lifted", "hard": "slipped"}


def test_report_counts_outcomes_by_label_source():
    needs_renderer()
    report = grip_report(6, random_state=1, crowd_accuracy=1.0, mean_delay=5.0)
    counts = report.counts()
    assert set(counts) == {"truth", "crowd", "guess"}
    assert counts["truth"] == {"lifted": 6, "crushed": 0, "slipped": 0}
    assert counts["crowd"]["lifted"] == 6
    assert sum(counts["guess"].values()) == 6
    assert report.summary()["requests"] == 6

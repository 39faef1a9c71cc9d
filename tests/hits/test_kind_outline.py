"""The outline kind: config, payload (images), answer validation naming polygon and vertex,
review drawing, consensus, gold, the all-done rule that re-posts or retires an image, and
the COCO export (checked with pycocotools)."""

from __future__ import annotations

import io
import math
from datetime import timedelta
from decimal import Decimal

import numpy as np
import pytest
from django.template.loader import render_to_string
from django.utils import timezone
from PIL import Image as PILImage

from crowdplatform.media.services import image_store
from crowdplatform.media.signing import media_reference
from crowdplatform.quality import coco
from crowdplatform.quality.geometry import iou, rasterize_polygon
from hits.kinds import HitKind, KindValidationError, get_kind, kind_choices
from hits.kinds.outline import (
    DEFAULT_CONFIG,
    clean_answer,
    clean_config,
    next_outlines_so_far,
)
from hits.models import HIT, Assignment
from hits.services import HitItem, assignment_approve, assignment_reject, campaign_create
from hits.services.outline import outline_campaign_coco, outline_image_advance
from tests.factories import RobotClientFactory, UserFactory

W, H = 120, 90
PAYLOAD = {"image_id": 1, "width": W, "height": H, "image_url": "/m/x.png", "outlines_so_far": []}
SQUARE = [[10, 10], [40, 10], [40, 40], [10, 40]]
BOWTIE = [[50, 10], [80, 40], [80, 10], [50, 40]]  # edges 0 and 2 cross


def errors_of(fn, *args) -> dict:
    with pytest.raises(KindValidationError) as exc:
        fn(*args)
    return exc.value.errors


def answer(*polygons, all_done=False):
    return {
        "polygons": [{"name": n, "points": p} for n, p in polygons],
        "all_done": all_done,
    }


def png(width=W, height=H, colour=(200, 180, 160)) -> bytes:
    buf = io.BytesIO()
    PILImage.new("RGB", (width, height), colour).save(buf, format="PNG")
    return buf.getvalue()


def circle(cx, cy, r, n=32, jitter=0.0, rng=None):
    pts = []
    for k in range(n):
        t = 2 * math.pi * k / n
        dx, dy = rng.normal(0, jitter, 2) if rng is not None else (0.0, 0.0)
        pts.append([round(cx + r * math.cos(t) + dx, 2), round(cy + r * math.sin(t) + dy, 2)])
    return pts


# ---------------------------------------------------------------- registration and config


def test_registered_and_implements_the_protocol():
    kind = get_kind("outline")
    assert isinstance(kind, HitKind)
    assert ("outline", kind.label) in kind_choices()
    assert kind.template == "hits/kinds/outline.html"
    assert callable(kind.gold_match)


def test_config_defaults_bounds_and_rules():
    assert clean_config({}) == DEFAULT_CONFIG
    assert clean_config({"all_done_rule": "majority", "all_done_k": 5})["all_done_k"] == 5
    assert "all_done_rule" in errors_of(clean_config, {"all_done_rule": "most"})
    assert "all_done_k" in errors_of(clean_config, {"all_done_k": 0})
    assert "all_done_k" in errors_of(clean_config, {"all_done_k": 2.5})
    assert "gold_iou" in errors_of(clean_config, {"gold_iou": 1.5})
    assert "min_area" in errors_of(clean_config, {"min_area": -1})
    assert "min_area" in errors_of(clean_config, {"min_area": True})
    assert "colour" in errors_of(clean_config, {"colour": "red"})


# ---------------------------------------------------------------- answers


def test_a_good_answer_is_cleaned_rounded_and_the_closing_vertex_dropped():
    got = clean_answer(
        answer((" Cup  ", [[10.004, 10], [40, 10], [40, 40], [10, 40], [10.004, 10]])),
        PAYLOAD,
        DEFAULT_CONFIG,
    )
    assert got == {
        "polygons": [
            {"name": "Cup", "points": [[10.0, 10.0], [40.0, 10.0], [40.0, 40.0], [10.0, 40.0]]}
        ],
        "all_done": False,
    }


def test_self_intersection_names_the_polygon_and_the_vertex():
    errors = errors_of(clean_answer, answer(("cup", SQUARE), ("bow", BOWTIE)), PAYLOAD, {})
    assert list(errors) == ["polygons[1].points[0]"]
    assert "cross" in errors["polygons[1].points[0]"]
    assert "polygon 2" in errors["polygons[1].points[0]"]  # people count from 1


def test_a_vertex_outside_the_image_is_named():
    outside = [[10, 10], [40, 10], [40, H + 5], [10, 40]]
    errors = errors_of(clean_answer, answer(("cup", outside)), PAYLOAD, {})
    assert list(errors) == ["polygons[0].points[2]"]
    assert "outside" in errors["polygons[0].points[2]"]
    # on the edge is inside
    edge = [[0, 0], [W, 0], [W, H]]
    assert clean_answer(answer(("table", edge)), PAYLOAD, {})["polygons"][0]["points"][1] == [W, 0]


def test_too_small_and_too_few_vertices_name_the_polygon():
    tiny = [[10, 10], [13, 10], [13, 13], [10, 13]]  # 9 px² < 16
    errors = errors_of(clean_answer, answer(("cup", SQUARE), ("crumb", tiny)), PAYLOAD, {})
    assert "too small" in errors["polygons[1].points"]
    # a campaign may lower the minimum
    assert clean_answer(answer(("crumb", tiny)), PAYLOAD, {"min_area": 5})["polygons"]
    errors = errors_of(clean_answer, answer(("line", [[1, 1], [30, 30]])), PAYLOAD, {})
    assert "at least 3 vertices" in errors["polygons[0].points"]


@pytest.mark.parametrize(
    ("points", "field"),
    [
        ([[1, 1], [30, "x"], [30, 30]], "polygons[0].points[1]"),
        ([[1, 1], [30, 1], [30]], "polygons[0].points[2]"),
        ([[1, 1], [30, 1], [30, float("nan")]], "polygons[0].points[2]"),
        ([[1, 1], [True, 1], [30, 30]], "polygons[0].points[1]"),
        ("1,1 2,2", "polygons[0].points"),
    ],
)
def test_malformed_vertices_are_named(points, field):
    assert field in errors_of(clean_answer, answer(("cup", points)), PAYLOAD, {})


def test_every_outline_needs_a_name():
    errors = errors_of(
        clean_answer, answer(("cup", SQUARE), ("  ", circle(80, 50, 20))), PAYLOAD, {}
    )
    assert list(errors) == ["polygons[1].name"]
    assert "polygons[0].name" in errors_of(clean_answer, answer(("x" * 61, SQUARE)), PAYLOAD, {})


def test_at_least_one_polygon_unless_all_done():
    errors = errors_of(clean_answer, answer(), PAYLOAD, {})
    assert "polygons" in errors and "all done" in errors["polygons"]
    assert clean_answer(answer(all_done=True), PAYLOAD, {}) == {"polygons": [], "all_done": True}
    # the last object and all done at once
    both = clean_answer(answer(("cup", SQUARE), all_done=True), PAYLOAD, {})
    assert both["all_done"] and len(both["polygons"]) == 1
    assert "all_done" in errors_of(clean_answer, {"polygons": [], "all_done": "yes"}, PAYLOAD, {})
    assert "colour" in errors_of(clean_answer, {"polygons": [], "colour": 1}, PAYLOAD, {})
    assert "polygons[0].colour" in errors_of(
        clean_answer, {"polygons": [{"name": "a", "points": SQUARE, "colour": 1}]}, PAYLOAD, {}
    )
    assert "answer" in errors_of(clean_answer, [SQUARE], PAYLOAD, {})


# ---------------------------------------------------------------- payloads and images


@pytest.fixture
def robot_client(db):
    return RobotClientFactory(name="robot-outline")


@pytest.fixture
def image(robot_client):
    stored, _ = image_store(upload=png(), client=robot_client)
    return stored


@pytest.mark.django_db
def test_payload_takes_size_and_url_from_the_stored_image(image):
    kind = get_kind("outline")
    cleaned = kind.validate_payload({"image_id": image.pk, "image_url": "https://evil/x.png"}, {})
    assert cleaned == {
        "image_id": image.pk,
        "width": W,
        "height": H,
        "image_url": media_reference(image.file.name),
        "outlines_so_far": [],
    }
    assert "width" in errors_of(kind.validate_payload, {"image_id": image.pk, "width": W + 1}, {})
    assert "image_id" in errors_of(kind.validate_payload, {"image_id": image.pk + 99}, {})
    assert "image_id" in errors_of(kind.validate_payload, {"image_id": "1"}, {})
    assert "payload" in errors_of(kind.validate_payload, [image.pk], {})


@pytest.mark.django_db
def test_outlines_so_far_are_checked_for_shape_and_place(image):
    kind = get_kind("outline")
    ok = kind.validate_payload(
        {"image_id": image.pk, "outlines_so_far": [{"name": "cup", "points": SQUARE}]}, {}
    )
    assert ok["outlines_so_far"] == [
        {"name": "cup", "points": [[float(x), float(y)] for x, y in SQUARE]}
    ]
    bad = {
        "image_id": image.pk,
        "outlines_so_far": [{"name": "cup", "points": [[1, 1], [2, 500], [3, 1]]}],
    }
    assert "outlines_so_far[0].points[1]" in errors_of(kind.validate_payload, bad, {})
    unnamed = {"image_id": image.pk, "outlines_so_far": [{"name": "", "points": SQUARE}]}
    assert "outlines_so_far[0].name" in errors_of(kind.validate_payload, unnamed, {})


@pytest.mark.django_db
def test_a_robot_may_use_only_its_own_uploads(image, robot_client):
    kind = get_kind("outline")
    other = RobotClientFactory(name="someone-else")
    assert kind.validate_payload_for_owner({"image_id": image.pk}, {}, owner_client=robot_client)
    errors = errors_of(
        lambda: kind.validate_payload_for_owner({"image_id": image.pk}, {}, owner_client=other)
    )
    assert errors == {"image_id": f"no image with id {image.pk}"}  # as if it did not exist
    # the robot's owner (a requester) may use it too; a stranger may not
    assert kind.validate_payload_for_owner(
        {"image_id": image.pk}, {}, owner_user=robot_client.owner
    )
    assert "image_id" in errors_of(
        lambda: kind.validate_payload_for_owner(
            {"image_id": image.pk}, {}, owner_user=UserFactory()
        )
    )


# ---------------------------------------------------------------- review and template


def test_render_answer_draws_the_polygons_over_the_image_and_escapes_names():
    html = get_kind("outline").render_answer(
        answer(("<b>cup</b>", SQUARE), ("plate", circle(80, 50, 20, n=12)), all_done=True),
        {**PAYLOAD, "outlines_so_far": [{"name": "fork", "points": [[1, 1], [5, 1], [5, 9]]}]},
    )
    assert html.startswith('<div class="hit-answer hit-answer-outline"')
    assert "<svg" in html and 'viewBox="0 0 120 90"' in html
    assert '<image href="/m/x.png"' in html
    assert html.count('class="outline-answer-polygon"') == 2
    assert 'points="10,10 40,10 40,40 10,40"' in html
    assert "<b>cup</b>" not in html and "&lt;b&gt;cup&lt;/b&gt;" in html
    assert "already outlined: fork" in html
    assert "All done" in html and "12 vertices" in html


def _render(payload, *, preview=False, assignment=None):
    return render_to_string(
        "hits/kinds/outline.html",
        {
            "payload": payload,
            "config": DEFAULT_CONFIG,
            "preview": preview,
            "assignment": assignment,
        },
    )


def test_template_has_the_tools_the_image_and_escapes_outlines_so_far():
    html = _render({**PAYLOAD, "outlines_so_far": [{"name": "</script><b>", "points": SQUARE}]})
    for tool in (
        "outline-zoom-in",
        "outline-zoom-out",
        "outline-fit",
        "outline-undo",
        "outline-all-done",
    ):
        assert f'id="{tool}"' in html
    assert 'data-width="120"' in html and 'data-height="90"' in html
    assert 'viewBox="0 0 120 90"' in html and 'href="/m/x.png"' in html
    assert 'id="outline-so-far"' in html and "</script><b>" not in html
    assert "outline.js" in html and "outline.css" in html
    assert "1 object outlined already" in html
    assert 'data-preview="0"' in html


def test_template_preview_disables_the_tools_and_shows_a_saved_answer():
    class Done:
        pk = 7
        answer = answer(("cup", SQUARE))

    html = _render(PAYLOAD, preview=True, assignment=Done())
    assert 'data-preview="1"' in html and html.count("disabled") >= 6
    assert 'id="outline-saved"' in html and 'data-draft="hits-outline-draft-7"' in html


# ---------------------------------------------------------------- consensus and gold


def test_consensus_of_three_noisy_outlines_recovers_the_objects():
    rng = np.random.default_rng(3)
    cup, plate = circle(35, 40, 20, n=40), [[70, 20], [110, 20], [110, 70], [70, 70]]
    answers = []
    for name in ("cup", "Cup ", "mug"):
        noisy_cup = circle(35, 40, 20, n=40, jitter=1.2, rng=rng)
        noisy_plate = [[x + rng.normal(0, 1.2), y + rng.normal(0, 1.2)] for x, y in plate]
        answers.append(answer(("plate", noisy_plate), (name, noisy_cup)))
    result = get_kind("outline").aggregate(PAYLOAD, answers)
    assert result["answers"] == 3 and result["done"] is False
    objects = {o["name"]: o for o in result["objects"]}
    assert set(objects) == {"cup", "plate"}  # names by majority, case and spaces ignored
    for name, truth in (("cup", cup), ("plate", plate)):
        obj = objects[name]
        mask = coco.decode(obj["mask"])
        assert mask.shape == (H, W)
        assert iou(mask, rasterize_polygon(truth, H, W)) >= 0.9
        assert obj["support"] == 3 and 0.85 <= obj["agreement"] <= 1.0
        assert obj["area"] == int(mask.sum())


def test_gold_matches_by_iou_with_the_campaigns_threshold():
    kind = get_kind("outline")
    gold = answer(("cup", SQUARE), ("plate", [[60, 10], [100, 10], [100, 60], [60, 60]]))
    shifted = [[x + 4, y] for x, y in SQUARE]  # IoU 26/34 ≈ 0.76
    assert kind.gold_match(answer(("cup", SQUARE)), gold)
    assert kind.gold_match(answer(("cup", shifted)), gold, {"gold_iou": 0.7})
    assert not kind.gold_match(answer(("cup", shifted)), gold, {"gold_iou": 0.8})
    # an invented object fails; "all done" while objects are missing fails
    invented = answer(("cup", SQUARE), ("ghost", [[10, 60], [30, 60], [30, 80]]))
    assert not kind.gold_match(invented, gold)
    assert not kind.gold_match(answer(("cup", SQUARE), all_done=True), gold)
    assert kind.gold_match(
        answer(*[(p["name"], p["points"]) for p in gold["polygons"]], all_done=True), gold
    )
    # a gold image with nothing left to outline: only "all done" with no outline is right
    nothing = answer(all_done=True)
    assert kind.gold_match(answer(all_done=True), nothing)
    assert not kind.gold_match(answer(("cup", SQUARE)), nothing)


# ---------------------------------------------------------------- the image pool


def _campaign(owner, image, *, config=None, per_hit=2, outlines=None):
    payload = {"image_id": image.pk}
    if outlines:
        payload["outlines_so_far"] = outlines
    return campaign_create(
        kind="outline",
        title="Outline the kitchen",
        reward=Decimal("0.10"),
        assignments_per_hit=per_hit,
        assignment_duration=timedelta(minutes=30),
        lifetime=timedelta(days=3),
        auto_approval_delay=timedelta(days=3),
        config=config or {},
        items=[HitItem(payload=payload)],
        owner_user=owner,
        publish=True,
    )


def _submitted(hit, worker, ans):
    now = timezone.now()
    return Assignment.objects.create(
        hit=hit,
        worker=worker,
        status=Assignment.Status.SUBMITTED,
        answer=clean_answer(ans, hit.payload, hit.campaign.config),
        accepted_at=now - timedelta(minutes=5),
        deadline=now + timedelta(minutes=25),
        submitted_at=now,
        auto_approve_at=now + timedelta(days=3),
    )


@pytest.mark.django_db
def test_an_image_is_reposted_with_the_consensus_until_a_worker_says_all_done(image, robot_client):
    campaign = _campaign(robot_client.owner, image)
    (first,) = campaign.hits.all()
    a1 = _submitted(first, UserFactory(), answer(("cup", SQUARE)))
    a2 = _submitted(first, UserFactory(), answer(("cup", [[11, 11], [41, 10], [40, 41], [10, 40]])))
    assert assignment_approve(assignment=a1)
    assert campaign.hits.count() == 1  # one answer still to come: the image waits
    assert assignment_approve(assignment=a2)

    second = campaign.hits.order_by("id").last()
    assert second.pk != first.pk and second.payload["image_id"] == image.pk
    (shown,) = second.payload["outlines_so_far"]
    assert shown["name"] == "cup"
    assert iou(rasterize_polygon(shown["points"], H, W), rasterize_polygon(SQUARE, H, W)) > 0.85
    # advancing again changes nothing (the new HIT has open slots)
    assert outline_image_advance(assignment=a2).status == "waiting"
    assert campaign.hits.count() == 2

    b1 = _submitted(second, UserFactory(), answer(("plate", circle(85, 50, 20)), all_done=True))
    b2 = _submitted(second, UserFactory(), answer(("spoon", [[60, 70], [110, 70], [110, 85]])))
    assert assignment_approve(assignment=b1)
    assert assignment_reject(assignment=b2, feedback="not a spoon")
    assert campaign.hits.count() == 2  # "one" worker said all done: out of the pool
    assert outline_image_advance(assignment=b2).status == "done"


@pytest.mark.django_db
def test_majority_rule_needs_most_of_the_last_k_answers(image, robot_client):
    campaign = _campaign(
        robot_client.owner, image, config={"all_done_rule": "majority", "all_done_k": 3}, per_hit=3
    )
    (first,) = campaign.hits.all()
    flags = [True, False, False]  # one of three is not a majority
    rows = [_submitted(first, UserFactory(), answer(("cup", SQUARE), all_done=f)) for f in flags]
    for row in rows:
        assignment_approve(assignment=row)
    assert campaign.hits.count() == 2
    second = campaign.hits.order_by("id").last()
    rows = [_submitted(second, UserFactory(), answer(all_done=True)) for _ in range(2)]
    rows.append(_submitted(second, UserFactory(), answer(("plate", circle(85, 50, 20)))))
    for row in rows:
        assignment_approve(assignment=row)
    assert campaign.hits.count() == 2  # two of the last three said all done


@pytest.mark.django_db
def test_max_rounds_and_other_kinds_and_gold_are_left_alone(image, robot_client):
    campaign = _campaign(robot_client.owner, image, config={"max_rounds": 1}, per_hit=1)
    (first,) = campaign.hits.all()
    row = _submitted(first, UserFactory(), answer(("cup", SQUARE)))
    assignment_approve(assignment=row)
    assert campaign.hits.count() == 1
    assert outline_image_advance(assignment=row).status == "max_rounds"
    gold = HIT.objects.create(
        campaign=campaign, payload=first.payload, is_gold=True, gold_answer=answer(("cup", SQUARE))
    )
    gold_row = _submitted(gold, UserFactory(), answer(("cup", SQUARE)))
    assert outline_image_advance(assignment=gold_row).status == "skipped"


def test_next_outlines_keep_the_given_ones_and_add_new_objects_only():
    given = [{"name": "fork", "points": [[100, 5], [115, 5], [115, 30], [100, 30]]}]
    round1 = ({**PAYLOAD, "outlines_so_far": given}, [answer(("cup", SQUARE))])
    # round 2: one worker outlines the cup again, another the plate
    round2 = (PAYLOAD, [answer(("cup", SQUARE)), answer(("plate", circle(75, 55, 18)))])
    shown = next_outlines_so_far([round1, round2])
    assert [o["name"] for o in shown] == ["fork", "cup", "plate"]


# ---------------------------------------------------------------- COCO export


@pytest.mark.django_db
def test_coco_export_validates_with_pycocotools_and_round_trips(image, robot_client):
    from pycocotools import mask as mask_utils
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    campaign = _campaign(robot_client.owner, image, per_hit=2)
    (first,) = campaign.hits.all()
    plate = circle(80, 50, 22, n=36)
    for shift in (0, 1):
        cup = [[x + shift, y] for x, y in SQUARE]
        row = _submitted(first, UserFactory(), answer(("cup", cup), ("Plate", plate)))
        assignment_approve(assignment=row)
    second = campaign.hits.order_by("id").last()
    row = _submitted(
        second, UserFactory(), answer(("spoon", [[20, 60], [60, 60], [60, 80]]), all_done=True)
    )
    row2 = _submitted(second, UserFactory(), answer(all_done=True))
    assignment_approve(assignment=row)
    assignment_approve(assignment=row2)

    doc = outline_campaign_coco(campaign=campaign)
    gt = COCO()
    gt.dataset = doc
    gt.createIndex()
    assert [c["name"] for c in gt.loadCats(gt.getCatIds())] == ["plate", "cup", "spoon"]
    assert gt.getImgIds() == [image.pk]
    anns = gt.loadAnns(gt.getAnnIds(imgIds=[image.pk]))
    assert len(anns) == 3 and [a["support"] for a in anns] == [2, 2, 1]
    by_name = {gt.cats[a["category_id"]]["name"]: a for a in anns}
    # pycocotools decodes every RLE into the consensus mask; area and box agree
    spoon = gt.annToMask(by_name["spoon"]).astype(bool)
    assert np.array_equal(spoon, rasterize_polygon([[20, 60], [60, 60], [60, 80]], H, W))
    for a in anns:
        m = gt.annToMask(a)
        assert m.sum() == a["area"] == mask_utils.area(a["segmentation"])
        assert list(mask_utils.toBbox(a["segmentation"])) == a["bbox"]
    # the same objects as polygons: pycocotools rasterises them close to the RLE masks
    poly_doc = outline_campaign_coco(campaign=campaign, segmentation="polygon")
    poly = COCO()
    poly.dataset = poly_doc
    poly.createIndex()
    for a, b in zip(anns, poly.loadAnns(poly.getAnnIds()), strict=True):
        assert isinstance(b["segmentation"], list)
        assert iou(gt.annToMask(a), poly.annToMask(b)) > 0.85
    # scored against itself, the export is perfect
    dets = gt.loadRes([{**a, "score": a["score"]} for a in anns])
    evaluator = COCOeval(gt, dets, iouType="segm")
    evaluator.params.areaRng = [[0, 1e10]]
    evaluator.params.areaRngLbl = ["all"]
    evaluator.evaluate()
    evaluator.accumulate()
    precision = evaluator.eval["precision"][0, :, :, 0, -1]  # IoU 0.5, all recalls, classes
    assert np.allclose(precision[precision > -1], 1.0)


# ---------------------------------------------------------------- through the robot API


@pytest.mark.django_db
def test_a_robot_creates_an_outline_campaign_and_reads_consensus_masks(robot_api, robot):
    client, _ = robot
    stored, _ = image_store(upload=png(), client=client)
    body = {
        "kind": "outline",
        "title": "Outline my table",
        "reward": "0.10",
        "assignments_per_hit": 1,
        "assignment_duration_seconds": 600,
        "lifetime_seconds": 86400,
        "auto_approval_delay_seconds": 3600,
        "config": {"all_done_rule": "majority", "all_done_k": 3},
        "payloads": [{"image_id": stored.pk}],
        "publish": True,
    }
    bad_gold = {"payload": {"image_id": stored.pk}, "answer": answer(("bow", BOWTIE))}
    refused = robot_api.post("/api/v1/campaigns/", {**body, "gold": [bad_gold]}, format="json")
    assert refused.status_code == 400
    assert any(k.endswith("polygons[0].points[0]") for k in refused.json()), refused.json()

    created = robot_api.post("/api/v1/campaigns/", body, format="json")
    assert created.status_code == 201, created.json()
    hit = HIT.objects.get(campaign_id=created.json()["id"])
    assert hit.payload["width"] == W and hit.payload["image_url"] == media_reference(
        stored.file.name
    )
    row = _submitted(hit, UserFactory(), answer(("cup", SQUARE)))
    assignment_approve(assignment=row)
    results = robot_api.get(f"/api/v1/campaigns/{created.json()['id']}/results/").json()
    (first,) = [r for r in results["results"] if r["hit_id"] == hit.pk]
    (obj,) = first["aggregate"]["objects"]
    assert obj["name"] == "cup" and obj["support"] == 1
    assert np.array_equal(coco.decode(obj["mask"]), rasterize_polygon(SQUARE, H, W))


@pytest.mark.django_db
def test_a_robot_cannot_show_workers_another_robots_image(robot_api, robot):
    from tests.factories import robot_with_token

    other, _ = robot_with_token(name="robot-b")
    foreign, _ = image_store(upload=png(), client=other)
    body = {
        "kind": "outline",
        "title": "Outline someone else's photo",
        "reward": "0.10",
        "assignments_per_hit": 1,
        "assignment_duration_seconds": 600,
        "lifetime_seconds": 86400,
        "auto_approval_delay_seconds": 3600,
        "payloads": [{"image_id": foreign.pk}],
    }
    refused = robot_api.post("/api/v1/campaigns/", body, format="json")
    assert refused.status_code == 400, refused.json()
    assert "payloads[0].image_id" in refused.json()
    assert not HIT.objects.exists()

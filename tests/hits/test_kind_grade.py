"""The grade kind and grading campaigns: validation, aggregation, rendering, the design of
grading campaigns, their results, and grading another campaign's submissions."""

from __future__ import annotations

import io
from collections import Counter
from datetime import timedelta
from decimal import Decimal
from statistics import mean

import pytest
from django.template.loader import render_to_string
from PIL import Image as PILImage

from crowdplatform.media.services import image_store
from crowdplatform.media.signing import media_reference
from hits.kinds import HitKind, KindValidationError, get_kind
from hits.kinds.grade import aggregate_grades, clean_answer, clean_config, clean_payload
from hits.models import HIT, Assignment, LedgerEntry
from hits.services import HitItem, assignment_accept, assignment_submit, campaign_create
from hits.services.grading import (
    grade_item_of,
    grading_campaign_create,
    grading_results,
    submissions_grading_apply,
    submissions_grading_create,
)
from tests.factories import RobotClientFactory, UserFactory


def grid(n: int) -> list[int]:
    cells = [0] * 81
    for i in range(n):
        cells[i] = 1 + i % 4
    return cells


def items(n: int = 4) -> list[dict]:
    kinds = ["image", "animation", "video", "grid"]
    out = []
    for i in range(n):
        kind = kinds[i % 4]
        item = {"id": f"m{i}", "kind": kind}
        if kind == "grid":
            item["grid"] = grid(i + 1)
        else:
            item["url"] = f"/media/renders/m{i}.{'mp4' if kind == 'video' else 'png'}"
        out.append(item)
    return out


def errors_of(fn, *args) -> dict:
    with pytest.raises(KindValidationError) as exc:
        fn(*args)
    return exc.value.errors


# --------------------------------------------------------------------------- the kind


def test_registered_with_the_protocol_and_config():
    kind = get_kind("grade")
    assert isinstance(kind, HitKind)
    assert kind.template == "hits/kinds/grade.html"
    assert kind.validate_config({}) == {"unusable_below": 6.0, "source_campaign": None}
    assert clean_config({"unusable_below": 7})["unusable_below"] == 7.0
    assert "unusable_below" in errors_of(clean_config, {"unusable_below": 11})
    assert "unusable_below" in errors_of(clean_config, {"unusable_below": "6"})
    assert "source_campaign" in errors_of(clean_config, {"source_campaign": "x"})
    assert "set_size" in errors_of(clean_config, {"set_size": 4})
    # the demo's example HIT is valid
    assert [clean_payload(p) for p in kind.example_payloads()] == kind.example_payloads()


def test_payload_of_four_to_ten_items_each_drawn_by_its_kind():
    p = {"items": items(4)}
    assert clean_payload(p) == p
    assert clean_payload({"items": items(10)})["items"][9]["kind"] == "animation"
    assert "items" in errors_of(clean_payload, {"items": items(3)})
    assert "items" in errors_of(clean_payload, {"items": items(11)})
    assert "set" in errors_of(clean_payload, {"items": items(4), "set": 1})
    bad = items(4)
    bad[1]["kind"] = "sound"
    assert "items[1].kind" in errors_of(clean_payload, {"items": bad})
    bad = items(4)
    del bad[0]["url"]
    assert "items[0].image_id" in errors_of(clean_payload, {"items": bad})
    bad = items(4)
    del bad[2]["url"]
    assert "items[2].url" in errors_of(clean_payload, {"items": bad})
    bad = items(4)
    bad[2]["image_id"] = 3  # videos are not in the images app
    assert "image_id" in errors_of(clean_payload, {"items": bad})
    bad = items(4)
    bad[0]["url"] = "https://elsewhere.example/m0.png"
    assert "items[0].url" in errors_of(clean_payload, {"items": bad})
    bad = items(4)
    bad[3]["url"] = "/x.png"  # a grid item has a grid, not a url
    assert "url" in errors_of(clean_payload, {"items": bad})
    bad = items(4)
    bad[3]["grid"] = [0] * 81
    assert "items[3].grid" in errors_of(clean_payload, {"items": bad})
    bad = items(4)
    bad[0]["url"] = "javascript:alert(1)"
    assert "items[0].url" in errors_of(clean_payload, {"items": bad})
    bad = items(4)
    bad[2]["id"] = "m0"
    assert "duplicate" in errors_of(clean_payload, {"items": bad})["items[2].id"]
    grouped = items(4)
    grouped[0]["group"] = "mug"
    assert clean_payload({"items": grouped})["items"][0]["group"] == "mug"
    grouped[0]["group"] = ""
    assert "items[0].group" in errors_of(clean_payload, {"items": grouped})


def test_every_item_graded_1_to_10_nothing_else():
    p = clean_payload({"items": items(4)})
    answer = {"grades": {"m0": 10, "m1": "3", "m2": 1, "m3": 7}}
    assert clean_answer(answer, p) == {"grades": {"m0": 10, "m1": 3, "m2": 1, "m3": 7}}
    assert errors_of(clean_answer, {"grades": {"m0": 1, "m1": 2, "m2": 3}}, p) == {
        "grades[m3]": "grade item 4 (1..10)"
    }
    extra = {"grades": {"m0": 1, "m1": 2, "m2": 3, "m3": 4, "m9": 5}}
    assert "grades[m9]" in errors_of(clean_answer, extra, p)
    for bad in (0, 11, 5.5, True, None, "ten", [5]):
        wrong = {"grades": {"m0": 1, "m1": bad, "m2": 3, "m3": 4}}
        assert "grades[m1]" in errors_of(clean_answer, wrong, p), bad
    assert "grades" in errors_of(clean_answer, {"grades": [1, 2, 3, 4]}, p)
    assert "answer" in errors_of(clean_answer, "1234", p)
    assert "note" in errors_of(clean_answer, {**answer, "note": "x"}, p)


def test_aggregate_means_bradley_terry_winner_and_unusable():
    p = clean_payload({"items": items(4)})
    answers = [
        {"grades": {"m0": 5, "m1": 3, "m2": 2, "m3": 1}},
        {"grades": {"m0": 4, "m1": 4, "m2": 1, "m3": 2}},
        {"grades": {"m0": 5, "m1": 2, "m2": 3, "m3": 1}},
        {"grades": {"m0": 7, "m1": 7, "m2": 7, "m3": 7}},  # trivial: left out
    ]
    kind = get_kind("grade")
    result = kind.aggregate(p, answers)
    counted = answers[:3]
    for item in ("m0", "m1", "m2", "m3"):
        grades = [a["grades"][item] for a in counted]
        row = result["items"][item]
        assert row["n"] == 3 and row["mean"] == pytest.approx(mean(grades))
        assert row["low"] <= row["mean"] <= row["high"]
        assert row["spread"] == max(grades) - min(grades)
    # the clear case: the best by mean is the strongest by Bradley-Terry
    by_mean = sorted(result["items"], key=lambda i: -result["items"][i]["mean"])
    by_bt = sorted(result["items"], key=lambda i: -result["items"][i]["bt"])
    assert by_mean[0] == by_bt[0] == "m0" and by_mean[-1] == by_bt[-1] == "m3"
    # best mean 14/3 < 6: the (single) group is unusable; a lower threshold makes it usable
    assert result["winners"] == {
        "all": {"item": "m0", "score": pytest.approx(14 / 3), "unusable": True}
    }
    assert result["unusable"] == ["all"]
    assert [t["answer"] for t in result["trivial"]] == [3]
    assert "same grade" in result["trivial"][0]["reason"]
    lenient = kind.aggregate(p, answers, {"unusable_below": 4})
    assert lenient["unusable"] == [] and lenient["winners"]["all"]["unusable"] is False
    assert kind.trivial_reason(answers[3], p, None) and not kind.trivial_reason(answers[0], p, None)


def test_best_per_group_uses_the_items_groups():
    groups = {"a1": "mug", "a2": "mug", "b1": "can", "b2": "can"}
    answers = [
        {"grades": {"a1": 9, "a2": 6, "b1": 4, "b2": 5}},
        {"grades": {"a1": 8, "a2": 7, "b1": 3, "b2": 5}},
    ]
    result = aggregate_grades(answers, groups, unusable_below=6)
    assert result["winners"]["mug"]["item"] == "a1"
    assert result["winners"]["can"]["item"] == "b2"
    assert result["unusable"] == ["can"]


def test_render_answer_draws_grades_as_bars():
    p = clean_payload({"items": items(4)})
    p["items"][0]["id"] = "<i>m0</i>"
    html = get_kind("grade").render_answer(
        {"grades": {"<i>m0</i>": 10, "m1": 5, "m2": 1, "m3": 7}}, p
    )
    assert html.count('class="grade-bar"') == 4
    assert "width:100%" in html and "width:50%" in html and "width:10%" in html
    assert "width:70%" in html
    assert "<i>m0</i>" not in html and "&lt;i&gt;m0&lt;/i&gt;" in html
    assert html.count("<table") == 1  # the grid item is drawn as its grid
    assert "▶ video" in html and "Trivial" not in html
    same = get_kind("grade").render_answer({"grades": {i["id"]: 4 for i in p["items"]}}, p)
    assert "Trivial" in same


def test_template_restores_a_saved_answer():
    p = clean_payload({"items": items(4)})

    class Saved:
        pk = 7
        answer = {"grades": {"m0": 9, "m1": 2, "m2": 5, "m3": 7}}

    html = render_to_string("hits/kinds/grade.html", {"payload": p, "assignment": Saved()})
    assert 'id="grade-saved"' in html and '"m0": 9' in html
    assert 'data-draft="hits-draft-7"' in html


def test_template_side_by_side_with_a_1_to_10_control_each():
    p = clean_payload({"items": items(4)})
    html = render_to_string("hits/kinds/grade.html", {"payload": p, "preview": False})
    assert "The better-looking one must score higher." in html
    assert html.count('type="radio"') == 40
    assert "Grade 10 for item 4" in html and "Grade 1 for item 1" in html
    assert html.count("<video ") == 1 and html.count("<img ") == 2
    assert html.count('class="grade-grid"') == 1 and "grade.js" in html
    preview = render_to_string("hits/kinds/grade.html", {"payload": p, "preview": True})
    assert preview.count("disabled") == 40 and 'data-preview="1"' in preview


@pytest.mark.django_db
def test_images_from_the_images_app_by_id_must_be_the_owners(requester, other_requester):
    robot = RobotClientFactory(owner=requester)
    pic = io.BytesIO()
    PILImage.new("RGB", (8, 8), (200, 10, 10)).save(pic, format="PNG")
    image, _ = image_store(upload=pic.getvalue(), client=robot)
    payload = {"items": [{"id": "m0", "kind": "animation", "image_id": image.pk}, *items(4)[1:]]}
    kind = get_kind("grade")
    cleaned = kind.validate_payload_for_owner(payload, {}, owner_user=requester)
    assert cleaned["items"][0] == {
        "id": "m0",
        "kind": "animation",
        "image_id": image.pk,
        "url": media_reference(image.file.name),
    }
    with pytest.raises(KindValidationError) as exc:
        kind.validate_payload_for_owner(payload, {}, owner_user=other_requester)
    assert exc.value.errors == {"items[0].image_id": f"no image with id {image.pk}"}
    with pytest.raises(KindValidationError) as exc:
        grading_campaign_create(owner_user=other_requester, items=payload["items"], repeats=1)
    (field,) = exc.value.errors  # the item's place in the shuffled set
    assert field.startswith("payloads[0].items[") and field.endswith("].image_id")


# --------------------------------------------------------------------------- grading campaigns


def _designed(campaign) -> list[list[str]]:
    return [[it["id"] for it in h.payload["items"]] for h in HIT.objects.filter(campaign=campaign)]


@pytest.mark.django_db
def test_grading_campaign_shows_every_item_three_times_never_twice_in_a_set(requester):
    models = [{"id": f"model{i}", "kind": "video", "url": f"/media/m{i}.mp4"} for i in range(16)]
    campaign = grading_campaign_create(owner_user=requester, items=models, seed=5, title="Mugs")
    assert campaign.kind == "grade" and campaign.assignments_per_hit == 1
    sets = _designed(campaign)
    assert len(sets) == 16 * 3 // 4
    assert all(len(s) == len(set(s)) == 4 for s in sets)
    assert Counter(i for s in sets for i in s) == {m["id"]: 3 for m in models}
    # configurable: sets of 5, every item twice
    five = grading_campaign_create(
        owner_user=requester, items=models[:10], set_size=5, repeats=2, seed=1
    )
    sets = _designed(five)
    assert all(len(set(s)) == 5 for s in sets)
    assert Counter(i for s in sets for i in s) == {m["id"]: 2 for m in models[:10]}


@pytest.mark.django_db
def test_grading_campaign_sets_stay_within_a_group_and_bad_designs_name_the_field(requester):
    models = [{"id": f"m{i}", "kind": "image", "url": f"/media/m{i}.png"} for i in range(12)]
    groups = {f"m{i}": "mug" if i < 8 else "can" for i in range(12)}
    campaign = grading_campaign_create(owner_user=requester, items=models, groups=groups, seed=2)
    for s in _designed(campaign):
        assert len({groups[i] for i in s}) == 1
    assert Counter(i for s in _designed(campaign) for i in s) == dict.fromkeys(groups, 3)
    with pytest.raises(KindValidationError) as exc:
        grading_campaign_create(owner_user=requester, items=models[:5])  # 15 places, sets of 4
    assert "set_size" in exc.value.errors and "5" in exc.value.errors["set_size"]
    with pytest.raises(KindValidationError) as exc:
        grading_campaign_create(owner_user=requester, items=models, groups={**groups, "m0": "x"})
    assert "group 'x'" in exc.value.errors["set_size"]
    with pytest.raises(KindValidationError) as exc:
        grading_campaign_create(
            owner_user=requester, items=[*models[:4], {"id": "m1", "kind": "gif"}]
        )
    assert "items[4].kind" in exc.value.errors
    assert HIT.objects.filter(campaign__kind="grade").count() == len(_designed(campaign))


def _grade_all(campaign, quality: dict[str, float], *, workers=None) -> None:
    """Workers accept every HIT and grade each item by ``quality`` (plus a per-worker tilt)."""
    hits = list(HIT.objects.filter(campaign=campaign).order_by("id"))
    workers = workers or [UserFactory(password=None) for _ in range(len(hits))]
    for n, hit in enumerate(hits):
        worker = workers[n % len(workers)]
        assignment = assignment_accept(hit=hit, worker=worker)
        grades = {}
        for k, item in enumerate(hit.payload["items"]):
            g = round(quality[item["id"]] + ((n + k) % 3 - 1) * 0.5)
            grades[item["id"]] = max(1, min(10, g))
        if len(set(grades.values())) == 1:  # keep answers informative
            first = hit.payload["items"][0]["id"]
            grades[first] = grades[first] + (1 if grades[first] < 10 else -1)
        assignment_submit(assignment=assignment, answer={"grades": grades})


@pytest.mark.django_db
def test_grading_results_find_the_winners_and_the_unusable_group(requester):
    models = [{"id": f"m{i}", "kind": "image", "url": f"/media/m{i}.png"} for i in range(8)]
    groups = {f"m{i}": "mug" if i < 4 else "can" for i in range(8)}
    quality = {"m0": 3, "m1": 9, "m2": 5, "m3": 6, "m4": 2, "m5": 4, "m6": 5, "m7": 3}
    campaign = grading_campaign_create(
        owner_user=requester, items=models, groups=groups, seed=3, publish=True
    )
    _grade_all(campaign, quality)
    results = grading_results(campaign)
    assert results["answers"] == HIT.objects.filter(campaign=campaign).count()
    assert all(row["n"] == row["shown"] == 3 for row in results["items"].values())
    assert results["winners"]["mug"]["item"] == "m1"
    assert results["winners"]["mug"]["unusable"] is False
    assert results["winners"]["can"]["item"] in ("m5", "m6")
    assert results["unusable"] == ["can"]
    best_bt = max(results["items"], key=lambda i: results["items"][i]["bt"])
    assert best_bt == "m1"


@pytest.mark.django_db
def test_grading_results_leave_trivial_answers_out(requester):
    models = [{"id": f"m{i}", "kind": "image", "url": f"/media/m{i}.png"} for i in range(4)]
    campaign = grading_campaign_create(
        owner_user=requester, items=models, repeats=1, seed=0, assignments_per_hit=2, publish=True
    )
    hit = HIT.objects.get(campaign=campaign)
    good, lazy = UserFactory(password=None), UserFactory(password=None)
    a = assignment_accept(hit=hit, worker=good)
    assignment_submit(assignment=a, answer={"grades": {"m0": 9, "m1": 2, "m2": 5, "m3": 7}})
    b = assignment_accept(hit=hit, worker=lazy)
    b = assignment_submit(
        assignment=b, answer={"grades": dict.fromkeys(["m0", "m1", "m2", "m3"], 1)}
    )
    assert b.status == "rejected"  # trivial work is rejected at once (test_supervision.py)
    assert grading_results(campaign)["items"]["m0"]["n"] == 1
    results = grading_results(campaign, statuses=("submitted", "approved", "rejected"))
    assert [t["assignment"] for t in results["trivial"]] == [b.pk]
    assert results["trivial"][0]["worker"] == lazy.pk
    assert results["items"]["m0"]["mean"] == 9 and results["items"]["m0"]["n"] == 1


# --------------------------------------------------------------------------- grading submissions


def _build_campaign(requester, n_hits: int):
    return campaign_create(
        kind="build",
        title="Build a house",
        reward=Decimal("0.20"),
        assignments_per_hit=1,
        assignment_duration=timedelta(minutes=30),
        lifetime=timedelta(days=3),
        auto_approval_delay=timedelta(days=3),
        config={"specified": "full"},
        items=[
            HitItem(
                payload={"class_name": "house", "part_names": ["roof", "wall", "door", "window"]}
            )
            for _ in range(n_hits)
        ],
        owner_user=requester,
        publish=True,
    )


@pytest.mark.django_db
def test_submissions_are_graded_by_other_workers_and_approved_or_rejected(requester):
    source = _build_campaign(requester, 6)
    builders = [UserFactory(username=f"builder{i}", password=None) for i in range(6)]
    submitted = []
    for i, (hit, builder) in enumerate(
        zip(HIT.objects.filter(campaign=source).order_by("id"), builders, strict=True)
    ):
        a = assignment_accept(hit=hit, worker=builder)
        cells = [0] * 81
        for j in range(i + 2):
            cells[j] = 1 if j % 2 else 2
        submitted.append(assignment_submit(assignment=a, answer={"cells": cells, "title": ""}))
    grade = submissions_grading_create(source, seed=4, publish=True)
    assert grade.kind == "grade" and grade.owner_user_id == requester.pk
    assert grade.config["source_campaign"] == source.pk
    sets = _designed(grade)
    ids = {f"assignment:{a.pk}" for a in submitted}
    shown = Counter(i for s in sets for i in s)
    assert set(shown) == ids and min(shown.values()) >= 3
    assert all(len(set(s)) == len(s) for s in sets)
    first_hit = HIT.objects.filter(campaign=grade).order_by("id").first()
    drawn = first_hit.payload["items"][0]
    original = Assignment.objects.get(pk=int(drawn["id"].split(":")[1]))
    assert drawn["kind"] == "grid" and drawn["grid"] == original.answer["cells"]

    # quality: the first two submissions are bad, the last two good, the middle two so-so
    quality = {f"assignment:{a.pk}": q for a, q in zip(submitted, [2, 2, 5, 5, 9, 9], strict=True)}
    graders = [UserFactory(username=f"grader{i}", password=None) for i in range(3)]
    # the first builder grades the first set too: their grade of their own submission is
    # not counted (everyone else's are)
    _grade_all(grade, quality, workers=[builders[0], *graders])
    own = f"assignment:{submitted[0].pk}"
    first_set = HIT.objects.filter(campaign=grade).order_by("id").first()
    assert own in [it["id"] for it in first_set.payload["items"]]
    results = grading_results(grade)
    for item_id, row in results["items"].items():
        assert row["n"] == row["shown"] - (item_id == own), item_id
    outcome = submissions_grading_apply(grade, approve_at=6, reject_below=4)
    assert sorted(outcome["rejected"]) == [submitted[0].pk, submitted[1].pk]
    assert sorted(outcome["approved"]) == [submitted[4].pk, submitted[5].pk]
    assert sorted(outcome["undecided"]) == [submitted[2].pk, submitted[3].pk]
    rejected = Assignment.objects.get(pk=submitted[0].pk)
    assert rejected.status == "rejected" and "/10" in rejected.feedback
    assert Assignment.objects.get(pk=submitted[5].pk).status == "approved"
    assert LedgerEntry.objects.filter(kind="reward", assignment_id=submitted[5].pk).count() == 1
    # applying again changes nothing
    again = submissions_grading_apply(grade, approve_at=6, reject_below=4)
    assert again["approved"] == again["rejected"] == []
    assert LedgerEntry.objects.filter(kind="reward", assignment_id=submitted[5].pk).count() == 1


@pytest.mark.django_db
def test_submissions_grading_needs_enough_drawable_submissions(requester, other_requester):
    source = _build_campaign(requester, 3)
    for hit in HIT.objects.filter(campaign=source):
        a = assignment_accept(hit=hit, worker=UserFactory(password=None))
        assignment_submit(assignment=a, answer={"cells": grid(3), "title": ""})
    with pytest.raises(KindValidationError) as exc:
        submissions_grading_create(source)
    assert "at least 4" in exc.value.errors["items"]
    models = [{"id": f"m{i}", "kind": "image", "url": f"/media/m{i}.png"} for i in range(4)]
    grade = grading_campaign_create(owner_user=requester, items=models, repeats=1)
    with pytest.raises(KindValidationError) as exc:
        grade_item_of("rate", {"ratings": {}}, {})  # ratings are not drawable
    assert "rate kind cannot be drawn" in exc.value.errors["kind"]
    with pytest.raises(ValueError, match="does not grade"):
        submissions_grading_apply(grade)
    foreign = grading_campaign_create(
        owner_user=other_requester, items=models, repeats=1, source_campaign=source.pk
    )
    with pytest.raises(ValueError, match="another requester"):
        submissions_grading_apply(foreign)

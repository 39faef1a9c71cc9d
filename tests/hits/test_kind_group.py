"""The group kind: config, payload and answer validation, consensus, gold, rendering."""

from __future__ import annotations

import io
import random
from datetime import timedelta
from decimal import Decimal

import pytest
from django.template.loader import render_to_string
from PIL import Image as PILImage
from sklearn.metrics import adjusted_rand_score

from crowdplatform.media.services import image_store
from crowdplatform.media.signing import media_reference
from hits.kinds import HitKind, KindValidationError, get_kind
from hits.kinds.group import clean_answer, clean_config, clean_payload, group_consensus
from hits.services import HitItem, campaign_create, gold_matches
from tests.factories import RobotClientFactory, UserFactory


def crops(n: int = 20) -> list[dict]:
    return [{"id": f"c{i}", "image_url": f"/media/crops/c{i}.png"} for i in range(n)]


def payload(n: int = 20) -> dict:
    return {"crops": crops(n)}


def errors_of(fn, *args, **kwargs) -> dict:
    with pytest.raises(KindValidationError) as exc:
        fn(*args, **kwargs)
    return exc.value.errors


# 20 crops of four planted objects: three of 6 crops and one of 2 (under min_size 5).
TRUTH = [[f"c{i}" for i in range(0, 6)], [f"c{i}" for i in range(6, 12)]]
TRUTH += [[f"c{i}" for i in range(12, 18)], ["c18", "c19"]]


def label_of(bins) -> dict[str, int]:
    return {c: b for b, members in enumerate(bins) for c in members}


def noisy(truth, rng: random.Random, moves: int) -> list[list[str]]:
    """The truth with ``moves`` crops put into another (random) bin."""
    bins = [list(b) for b in truth]
    for _ in range(moves):
        src = rng.choice([b for b in bins if len(b) > 1])
        crop = src.pop(rng.randrange(len(src)))
        rng.choice([b for b in bins if b is not src]).append(crop)
    return bins


def test_registered_with_the_protocol_and_config_defaults():
    kind = get_kind("group")
    assert isinstance(kind, HitKind)
    assert kind.template == "hits/kinds/group.html"
    assert kind.validate_config({}) == {"min_size": 5, "gold_min_ari": 0.8}
    assert clean_config({"min_size": 3, "gold_min_ari": 0.5}) == {
        "min_size": 3,
        "gold_min_ari": 0.5,
    }
    assert "min_size" in errors_of(clean_config, {"min_size": 0})
    assert "min_size" in errors_of(clean_config, {"min_size": 2.5})
    assert "min_size" in errors_of(clean_config, {"min_size": True})
    assert "gold_min_ari" in errors_of(clean_config, {"gold_min_ari": 1.5})
    assert "colour" in errors_of(clean_config, {"colour": "red"})


def test_payload_up_to_twenty_crops_with_safe_urls():
    assert clean_payload(payload()) == payload()
    assert "crops" in errors_of(clean_payload, payload(21))
    assert "crops" in errors_of(clean_payload, payload(1))
    assert "crops" in errors_of(clean_payload, {"crops": "c1"})
    assert "title" in errors_of(clean_payload, {**payload(), "title": "x"})
    p = payload(3)
    p["crops"][2]["id"] = "c0"
    assert "duplicate" in errors_of(clean_payload, p)["crops[2].id"]
    p = payload(3)
    p["crops"][1] = {"id": "c1"}
    assert "crops[1].image_id" in errors_of(clean_payload, p)
    p["crops"][1] = {"id": "c1", "image_id": "7"}
    assert "crops[1].image_id" in errors_of(clean_payload, p)
    p["crops"][1] = {"id": "c1", "image_id": 7, "mask": 1}
    assert "mask" in errors_of(clean_payload, p)
    p["crops"][1] = ["c1", "/media/x.png"]
    assert "crops[1]" in errors_of(clean_payload, p)
    ok = ["/media/a.png", "/static/hits/x.webp"]
    for url in ok:
        p = payload(3)
        p["crops"][0]["image_url"] = url
        assert clean_payload(p)["crops"][0]["image_url"] == url
    bad = [
        "https://cdn.example.org/a.png",
        "http://robot.local/x.webp",
        "javascript:alert(1)",
        "data:image/png;base64,AAAA",
        "//evil.example/a.png",
        "media/a.png",
        "/a b.png",
        '/a".png',
        "https://",
        "",
    ]
    for url in bad:
        p = payload(3)
        p["crops"][0]["image_url"] = url
        assert "crops[0].image_url" in errors_of(clean_payload, p), url


def png(seed: int) -> bytes:
    img = PILImage.new("RGB", (8, 8), (seed % 256, 40, 90))
    out = io.BytesIO()
    img.save(out, format="PNG")
    return out.getvalue()


@pytest.mark.django_db
def test_crops_from_the_images_app_get_their_stored_url_and_must_be_the_owners(requester):
    robot = RobotClientFactory(owner=requester)
    stranger_robot = RobotClientFactory()
    mine = [image_store(upload=png(i), client=robot)[0] for i in range(3)]
    theirs, _ = image_store(upload=png(99), client=stranger_robot)
    kind = get_kind("group")
    p = {"crops": [{"id": f"c{i}", "image_id": im.pk} for i, im in enumerate(mine)]}
    p["crops"][2]["image_url"] = "/elsewhere.png"  # replaced by the stored image's URL
    cleaned = kind.validate_payload(p, {})
    assert [c["image_url"] for c in cleaned["crops"]] == [
        media_reference(im.file.name) for im in mine
    ]
    assert kind.validate_payload(cleaned, {}) == cleaned  # stored payloads re-validate
    for owner in ({"owner_client": robot}, {"owner_user": requester}):
        assert kind.validate_payload_for_owner(p, {}, **owner) == cleaned
    foreign = {"crops": [*p["crops"][:2], {"id": "c9", "image_id": theirs.pk}]}
    assert kind.validate_payload(foreign, {})["crops"][2]["image_url"] == media_reference(
        theirs.file.name
    )
    for owner in ({"owner_client": robot}, {"owner_user": requester}):
        errors = errors_of(kind.validate_payload_for_owner, foreign, {}, **owner)
        assert errors == {"crops[2].image_id": f"no image with id {theirs.pk}"}
    admin = UserFactory(username="root", is_superuser=True, password=None)
    assert kind.validate_payload_for_owner(foreign, {}, owner_user=admin)["crops"][2]["image_id"]
    missing = {"crops": [*p["crops"][:2], {"id": "c9", "image_id": 10**6}]}
    assert "crops[2].image_id" in errors_of(kind.validate_payload, missing, {})
    # the campaign services check the owner
    with pytest.raises(KindValidationError) as exc:
        campaign_create(
            kind="group",
            title="Sort",
            reward=Decimal("0.1"),
            assignments_per_hit=1,
            assignment_duration=timedelta(minutes=5),
            lifetime=timedelta(days=1),
            auto_approval_delay=timedelta(days=1),
            items=[HitItem(payload=foreign)],
            owner_client=robot,
        )
    assert "payloads[0].crops[2].image_id" in exc.value.errors


def test_answer_is_a_partition_and_errors_name_the_place():
    p = payload(6)
    answer = {"bins": [["c0", "c2"], [], ["c1", "c3", "c4"], ["c5"]]}
    assert clean_answer(answer, p) == {"bins": [["c0", "c2"], ["c1", "c3", "c4"], ["c5"]]}

    missing = errors_of(clean_answer, {"bins": [["c0", "c1"], ["c2", "c3"]]}, p)
    assert list(missing) == ["bins"] and "2 left: c4, c5" in missing["bins"]
    dup = errors_of(clean_answer, {"bins": [["c0", "c1"], ["c2", "c0"]]}, p)
    assert dup == {"bins[1][1]": "crop 'c0' is already in bin 1"}
    unknown = errors_of(clean_answer, {"bins": [["c0", "c9"]]}, p)
    assert "not a crop of this HIT" in unknown["bins[0][1]"]
    assert "bins[0][0]" in errors_of(clean_answer, {"bins": [[0, 1]]}, p)
    assert "bins[1]" in errors_of(clean_answer, {"bins": [["c0"], "c1"]}, p)
    assert "bins" in errors_of(clean_answer, {"bins": {"a": ["c0"]}}, p)
    assert "bins" in errors_of(clean_answer, {}, p)
    assert "answer" in errors_of(clean_answer, [["c0"]], p)
    assert "comment" in errors_of(clean_answer, {"bins": [], "comment": "x"}, p)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_consensus_recovers_planted_objects_and_drops_the_small_one(seed):
    rng = random.Random(seed)
    answers = [{"bins": noisy(TRUTH, rng, moves=1)} for _ in range(5)]
    result = get_kind("group").aggregate(payload(), answers, {"min_size": 5})
    assert sorted(map(sorted, result["clusters"])) == sorted(map(sorted, TRUTH[:3]))
    assert sorted(result["dropped"]) == ["c18", "c19"]
    # the kept clusters are the big ones of the whole clustering
    partition = result["partition"]
    assert sorted(map(sorted, result["clusters"])) == sorted(
        sorted(b) for b in partition if len(b) >= 5
    )
    # each answer's agreement is its ARI with the whole clustering (scikit-learn as reference)
    consensus = label_of(partition)
    for answer, ari in zip(answers, result["answer_ari"], strict=True):
        mine = label_of(answer["bins"])
        ids = sorted(mine)
        expected = adjusted_rand_score([consensus[i] for i in ids], [mine[i] for i in ids])
        assert ari == pytest.approx(expected)
        assert ari < 1.0
    # min_size comes from the config: 1 keeps every cluster
    kept = get_kind("group").aggregate(payload(), answers, {"min_size": 1})
    assert sorted(map(sorted, kept["clusters"])) == sorted(map(sorted, partition))
    assert kept["dropped"] == []


def test_consensus_flags_everything_in_one_bin_as_trivial():
    rng = random.Random(3)
    answers = [{"bins": noisy(TRUTH, rng, moves=1)} for _ in range(4)]
    answers.append({"bins": [[c for b in TRUTH for c in b]]})
    result = group_consensus(answers, min_size=5)
    assert [t["answer"] for t in result["trivial"]] == [4]
    assert "one bin" in result["trivial"][0]["reason"]
    assert result["answer_ari"][4] == pytest.approx(0.0)
    assert group_consensus([])["clusters"] == []


def test_gold_is_matched_by_ari_at_least_the_configured_threshold():
    kind = get_kind("group")
    one_off = noisy(TRUTH, random.Random(1), moves=1)
    truth = label_of(TRUTH)
    mine = label_of(one_off)
    ari = adjusted_rand_score([truth[c] for c in mine], list(mine.values()))
    assert 0.5 < ari < 1
    gold = {"bins": TRUTH}
    assert kind.gold_match({"bins": TRUTH}, gold)
    assert kind.gold_match({"bins": one_off}, gold, {"gold_min_ari": ari})
    assert not kind.gold_match({"bins": one_off}, gold, {"gold_min_ari": min(1.0, ari + 0.01)})
    everything = {"bins": [[c for b in TRUTH for c in b]]}
    assert not kind.gold_match(everything, gold, {"gold_min_ari": -1})
    assert "one bin" in kind.trivial_reason(everything, payload(), gold)
    assert kind.trivial_reason(everything, payload(), None) is None
    # the HIT machinery passes the campaign's config on
    strict = {"min_size": 5, "gold_min_ari": min(1.0, ari + 0.01)}
    loose = {"min_size": 5, "gold_min_ari": ari - 0.01}
    common = {"kind_name": "group", "answer": {"bins": one_off}, "gold_answer": gold}
    assert not gold_matches(**common, config=strict)
    assert gold_matches(**common, config=loose)


def test_render_answer_shows_bins_as_rows_of_crops_escaped():
    p = payload(4)
    p["crops"][0]["id"] = "<b>x</b>"
    html = get_kind("group").render_answer({"bins": [["<b>x</b>", "c1"], ["c2", "c3"]]}, p)
    assert html.count('class="group-answer-bin"') == 2
    assert html.count("<img ") == 4
    assert "Bin 1 (2)" in html and "Bin 2 (2)" in html
    assert "<b>x</b>" not in html and "&lt;b&gt;x&lt;/b&gt;" in html
    assert 'src="/media/crops/c2.png"' in html


def test_template_puts_every_crop_in_the_tray():
    p = payload()
    html = render_to_string("hits/kinds/group.html", {"payload": p, "preview": False})
    assert html.count('class="group-crop"') == 20
    assert 'id="group-crops"' in html and "group.js" in html and 'id="group-new"' in html
    assert 'src="/media/crops/c19.png"' in html
    assert "Every picture must end" in html
    preview = render_to_string("hits/kinds/group.html", {"payload": p, "preview": True})
    assert preview.count("disabled") == 21 and 'data-preview="1"' in preview


def test_template_restores_a_saved_answer():
    class Saved:
        pk = 3
        answer = {"bins": [["c0", "c1"], ["c2", "c3"]]}

    html = render_to_string("hits/kinds/group.html", {"payload": payload(4), "assignment": Saved()})
    assert 'id="group-saved"' in html and '[["c0", "c1"], ["c2", "c3"]]' in html
    assert 'data-draft="hits-draft-3"' in html

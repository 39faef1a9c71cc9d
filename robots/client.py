"""PURE of Django: the Python SDK robot clients use to talk to crowdplatform over HTTP.

Everything goes through the public REST API with a robot token, exactly as a robot on
another machine would do it::

    from robots.client import Client

    robot = Client("http://127.0.0.1:8000", token)
    image = robot.upload_image("mug.png")
    request = robot.request_label(attribute_group="stiffness", bbox=[0, 0, 64, 64],
                                  image_id=image["id"])
    label = robot.wait_for_label(request["id"], timeout=600)

    request = robot.request_label(..., on_accept_job={"kind": "sort_bottle",
                                                      "payload": {"bottle": "b3"}})
    job = robot.claim_job()               # the oldest pending robot job, under a lease
    if job is not None:
        robot.report_progress(job, {"placed": 3, "of": 12})
        robot.report_outcome(job, "done", {"built": True})

Errors raise :class:`CrowdPlatformError` carrying the HTTP status and the JSON body
(``{"detail": ...}`` or per-field messages).
"""

from __future__ import annotations

import base64
import hashlib
import hmac
import json
import time
import uuid
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import requests


class CrowdPlatformError(Exception):
    """The platform answered with an error status."""

    def __init__(self, status: int, payload: Any) -> None:
        super().__init__(f"HTTP {status}: {payload}")
        self.status = status
        self.payload = payload


class WebhookVerificationError(Exception):
    """A webhook whose signature, timestamp or headers do not check out: do not trust it."""


def verify_webhook(
    secret: str,
    body: bytes,
    headers: Mapping[str, str],
    *,
    tolerance: float = 300.0,
    now: float | None = None,
) -> dict[str, Any]:
    """Check a webhook from the platform and return its JSON body.

    The platform signs per Standard Webhooks: ``webhook-signature`` holds
    ``v1,<base64 HMAC-SHA256>`` of ``"<webhook-id>.<webhook-timestamp>.<body>"`` under the
    robot client's webhook secret (its UTF-8 bytes). Pass the raw body bytes as received.
    A timestamp more than ``tolerance`` seconds from now is refused (a replayed request).
    Deliveries are at least once: dedupe on ``webhook-id`` (= the body's
    ``delivery_id``).

    Raises
    ------
    WebhookVerificationError
    """
    lower = {k.lower(): v for k, v in headers.items()}
    try:
        msg_id = lower["webhook-id"]
        timestamp = lower["webhook-timestamp"]
        signatures = lower["webhook-signature"]
    except KeyError as exc:
        raise WebhookVerificationError(f"missing header {exc.args[0]}") from None
    try:
        sent_at = int(timestamp)
    except ValueError:
        raise WebhookVerificationError("webhook-timestamp is not an integer") from None
    if abs((time.time() if now is None else now) - sent_at) > tolerance:
        raise WebhookVerificationError("webhook-timestamp is too far from now")
    signed = f"{msg_id}.{timestamp}.".encode() + body
    expected = base64.b64encode(hmac.new(secret.encode("utf-8"), signed, hashlib.sha256).digest())
    for candidate in signatures.split():
        version, _, value = candidate.partition(",")
        if version == "v1" and hmac.compare_digest(value.encode(), expected):
            payload: dict[str, Any] = json.loads(body)
            return payload
    raise WebhookVerificationError("no signature matches")


class Client:
    """A thin client over the REST API (token authentication)."""

    def __init__(self, base_url: str, token: str, *, timeout: float = 10.0) -> None:
        self.base_url = base_url.rstrip("/")
        self.session = requests.Session()
        self.session.headers["Authorization"] = f"Token {token}"
        self.session.headers["Accept"] = "application/json"
        self.timeout = timeout

    # -- plumbing -------------------------------------------------------------------
    def request(self, method: str, path: str, **kwargs: Any) -> Any:
        """Call ``path`` (relative to the base URL) and return the decoded JSON body."""
        response = self.session.request(
            method, f"{self.base_url}{path}", timeout=self.timeout, **kwargs
        )
        try:
            payload: Any = response.json() if response.content else None
        except ValueError:
            payload = response.text
        if response.status_code >= 400:
            raise CrowdPlatformError(response.status_code, payload)
        return payload

    def paginate(self, path: str, **params: Any) -> Iterator[dict[str, Any]]:
        """Every item of a paginated list, following ``next`` links."""
        page: Any = self.request("GET", path, params=params or None)
        while True:
            yield from page["results"]
            if not page.get("next"):
                return
            page = self.request("GET", page["next"].removeprefix(self.base_url))

    def me(self) -> dict[str, Any]:
        result: dict[str, Any] = self.request("GET", "/api/v1/me/")
        return result

    # -- labels (tile-matching game) --------------------------------------------------
    def upload_image(self, file: str | Path | BinaryIO) -> dict[str, Any]:
        """Upload a PNG/JPEG/WebP image; an identical upload returns the same id."""
        result: dict[str, Any] = self._with_file("POST", "/api/v1/images/", "file", file, data=None)
        return result

    def request_label(
        self,
        *,
        attribute_group: str | int,
        bbox: Sequence[int],
        image_id: int | None = None,
        image: str | Path | BinaryIO | None = None,
        hints: Sequence[str] | None = None,
        min_matches: int | None = None,
        accept_confidence: float | None = None,
        callback_url: str | None = None,
        on_accept_job: Mapping[str, Any] | None = None,
    ) -> dict[str, Any]:
        """Ask people which attribute of ``attribute_group`` the box shows.

        ``on_accept_job`` (``{"kind": "sort_bottle", "payload": {...}}``) makes the
        platform create that robot job for you once the label is accepted; its payload
        then also holds ``"label": {"id", "attribute", "confidence", ...}``, so
        :meth:`claim_jobs` is all the robot needs to act on the answer.
        """
        if (image_id is None) == (image is None):
            raise ValueError("give exactly one of image_id or image")
        fields: dict[str, Any] = {"attribute_group": attribute_group, "bbox": list(bbox)}
        optional = {
            "hints": list(hints) if hints is not None else None,
            "min_matches": min_matches,
            "accept_confidence": accept_confidence,
            "callback_url": callback_url,
            "on_accept_job": dict(on_accept_job) if on_accept_job is not None else None,
        }
        fields.update({k: v for k, v in optional.items() if v is not None})
        if image_id is not None:
            fields["image_id"] = image_id
            result: dict[str, Any] = self.request("POST", "/api/v1/label-requests/", json=fields)
            return result
        assert image is not None
        form = {
            key: (",".join(map(str, value)) if key == "bbox" else value)
            for key, value in fields.items()
            if key != "hints"
        }
        if "on_accept_job" in form:  # a form field carries the object as JSON text
            form["on_accept_job"] = json.dumps(form["on_accept_job"])
        form_items: list[tuple[str, Any]] = list(form.items())
        form_items += [("hints", hint) for hint in fields.get("hints", [])]
        result = self._with_file("POST", "/api/v1/label-requests/", "image", image, data=form_items)
        return result

    def label(self, label_id: int) -> dict[str, Any]:
        result: dict[str, Any] = self.request("GET", f"/api/v1/label-requests/{label_id}/")
        return result

    def labels(self, **filters: Any) -> Iterator[dict[str, Any]]:
        """Your label requests (filters: ``status``, ``attribute_group``)."""
        return self.paginate("/api/v1/label-requests/", **filters)

    def withdraw_label(self, label_id: int) -> None:
        self.request("DELETE", f"/api/v1/label-requests/{label_id}/")

    def wait_for_label(
        self, label_id: int, *, timeout: float = 600.0, poll: float = 5.0
    ) -> dict[str, Any]:
        """Poll until the label is accepted (or withdrawn); raises TimeoutError."""
        deadline = time.monotonic() + timeout
        while True:
            label = self.label(label_id)
            if label["status"] != "request" or time.monotonic() >= deadline:
                break
            time.sleep(poll)
        if label["status"] == "request":
            raise TimeoutError(f"label {label_id} not accepted within {timeout} s")
        return label

    def attribute_groups(self) -> Iterator[dict[str, Any]]:
        return self.paginate("/api/v1/attribute-groups/")

    # -- HIT campaigns -----------------------------------------------------------------
    def create_campaign(self, **campaign: Any) -> dict[str, Any]:
        """Create a campaign: kind, title, reward, assignments_per_hit, durations in
        seconds, config and payloads (see the API docs); ``publish=True`` starts it;
        ``on_finish_job={"kind": ..., "payload": {...}}`` makes the platform create that
        robot job for you when the campaign finishes."""
        result: dict[str, Any] = self.request("POST", "/api/v1/campaigns/", json=campaign)
        return result

    def campaign(self, campaign_id: int) -> dict[str, Any]:
        result: dict[str, Any] = self.request("GET", f"/api/v1/campaigns/{campaign_id}/")
        return result

    def publish_campaign(self, campaign_id: int) -> dict[str, Any]:
        result: dict[str, Any] = self.request("POST", f"/api/v1/campaigns/{campaign_id}/publish/")
        return result

    def campaign_results(self, campaign_id: int) -> Any:
        return self.request("GET", f"/api/v1/campaigns/{campaign_id}/results/")

    # -- outline, group, grade -------------------------------------------------------------
    def create_grading_campaign(
        self, items: Sequence[Mapping[str, Any]], **options: Any
    ) -> dict[str, Any]:
        """A grade campaign over ``items`` (``set_size``, ``repeats``, ``publish``, ...)."""
        body = {"items": [dict(i) for i in items], **options}
        result: dict[str, Any] = self.request("POST", "/api/v1/campaigns/grading/", json=body)
        return result

    def campaign_consensus(self, campaign_id: int) -> dict[str, Any]:
        """Outline: ``coco`` (RLE masks); group: ``clusters``; grade: ``winners``/``unusable``."""
        result: dict[str, Any] = self.request("GET", f"/api/v1/campaigns/{campaign_id}/consensus/")
        return result

    def create_pipeline(self, image_ids: Sequence[int], **options: Any) -> dict[str, Any]:
        """Outline these images, group the consensus masks, return the clusters."""
        body = {"image_ids": list(image_ids), **options}
        result: dict[str, Any] = self.request("POST", "/api/v1/pipelines/", json=body)
        return result

    def pipeline(self, pipeline_id: int) -> dict[str, Any]:
        result: dict[str, Any] = self.request("GET", f"/api/v1/pipelines/{pipeline_id}/")
        return result

    def pipelines(self) -> Iterator[dict[str, Any]]:
        return self.paginate("/api/v1/pipelines/")

    def wait_for_pipeline(
        self, pipeline_id: int, *, timeout: float = 3600.0, interval: float = 10.0
    ) -> dict[str, Any]:
        """Poll until the pipeline is no longer running; TimeoutError after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while True:
            found = self.pipeline(pipeline_id)
            if found["status"] != "running":
                return found
            if time.monotonic() >= deadline:
                raise TimeoutError(f"pipeline {pipeline_id} still at {found['stage']}")
            time.sleep(interval)

    # -- goal-based imitation ------------------------------------------------------------
    def imitation_infer(self, grid: Sequence[int], missing: Sequence[str | int] = ()) -> Any:
        return self.request(
            "POST", "/api/v1/imitation/infer/", json={"grid": list(grid), "missing": list(missing)}
        )

    def imitation_candidates(self, grid: Sequence[int], class_name: str | None = None) -> Any:
        body: dict[str, Any] = {"grid": list(grid)}
        if class_name:
            body["class_name"] = class_name
        return self.request("POST", "/api/v1/imitation/candidates/", json=body)

    def imitation_train(self) -> dict[str, Any]:
        result: dict[str, Any] = self.request("POST", "/api/v1/imitation/train/", json={})
        return result

    def imitation_models(self) -> Iterator[dict[str, Any]]:
        return self.paginate("/api/v1/imitation/models/")

    # -- robot jobs ----------------------------------------------------------------------
    def robot_jobs(
        self, status: str | None = None, kind: str | None = None
    ) -> Iterator[dict[str, Any]]:
        """Your jobs, oldest first (``status``: pending, claimed, running, done, failed,
        cancelled; ``kind``: build_model, sort_bottle, grasp_object, generic)."""
        filters = {k: v for k, v in {"status": status, "kind": kind}.items() if v is not None}
        return self.paginate("/api/v1/robot-jobs/", **filters)

    def robot_job(self, job_id: int) -> dict[str, Any]:
        result: dict[str, Any] = self.request("GET", f"/api/v1/robot-jobs/{job_id}/")
        return result

    def claim_jobs(
        self,
        *,
        limit: int = 1,
        lease_seconds: int | None = None,
        kinds: Sequence[str] | None = None,
        claim_id: str | None = None,
        retries: int = 2,
    ) -> list[dict[str, Any]]:
        """Claim up to ``limit`` of your oldest pending jobs under a lease; returns them
        (oldest first, possibly none). Each job carries its ``claim_id``.

        The claim is idempotent: it is sent with one ``claim_id`` (a fresh UUID unless
        given), and a connection error or a 5xx is retried ``retries`` times with the same
        id, so a claim whose answer was lost returns the jobs it took, never more.
        """
        body: dict[str, Any] = {"claim_id": claim_id or uuid.uuid4().hex, "limit": limit}
        if lease_seconds is not None:
            body["lease_seconds"] = lease_seconds
        if kinds:
            body["kinds"] = list(kinds)
        result: dict[str, Any] = self._retried("POST", "/api/v1/robot-jobs/claim/", body, retries)
        jobs: list[dict[str, Any]] = result["jobs"]
        return jobs

    def claim_job(
        self,
        *,
        lease_seconds: int | None = None,
        kinds: Sequence[str] | None = None,
        claim_id: str | None = None,
        retries: int = 2,
    ) -> dict[str, Any] | None:
        """Claim your oldest pending job (see :meth:`claim_jobs`); None when none is pending."""
        jobs = self.claim_jobs(
            limit=1, lease_seconds=lease_seconds, kinds=kinds, claim_id=claim_id, retries=retries
        )
        return jobs[0] if jobs else None

    def report_progress(
        self,
        job: int | Mapping[str, Any],
        progress: Mapping[str, Any],
        *,
        claim_id: str | None = None,
        retries: int = 2,
    ) -> dict[str, Any]:
        """Report progress on a claimed job (a JSON object; it replaces the last report)
        and renew its lease. ``job`` is its id or the job as claimed (then its claim id is
        sent too, and a 409 says the lease was lost or the job cancelled)."""
        job_id, held_by = self._job_ref(job, claim_id)
        body: dict[str, Any] = {"progress": dict(progress)}
        if held_by:
            body["claim_id"] = held_by
        path = f"/api/v1/robot-jobs/{job_id}/progress/"
        result: dict[str, Any] = self._retried("POST", path, body, retries)
        return result

    def report_outcome(
        self,
        job: int | Mapping[str, Any],
        status: str,
        outcome: Mapping[str, Any] | None = None,
        *,
        claim_id: str | None = None,
        retries: int = 2,
    ) -> dict[str, Any]:
        """Finish a claimed job: ``status`` is ``done`` or ``failed``, ``outcome`` a JSON
        object. Final and idempotent: the same report again returns the job unchanged (so
        it is retried on connection errors); a different one raises with status 409."""
        job_id, held_by = self._job_ref(job, claim_id)
        body: dict[str, Any] = {"status": status, "outcome": dict(outcome or {})}
        if held_by:
            body["claim_id"] = held_by
        path = f"/api/v1/robot-jobs/{job_id}/outcome/"
        result: dict[str, Any] = self._retried("POST", path, body, retries)
        return result

    # -- helpers -----------------------------------------------------------------------
    @staticmethod
    def _job_ref(job: int | Mapping[str, Any], claim_id: str | None) -> tuple[int, str | None]:
        if isinstance(job, Mapping):
            return int(job["id"]), claim_id or job.get("claim_id") or None
        return int(job), claim_id

    def _retried(self, method: str, path: str, body: dict[str, Any], retries: int) -> Any:
        """An idempotent call: retried on connection errors, timeouts and 5xx answers."""
        for attempt in range(retries + 1):
            try:
                return self.request(method, path, json=body)
            except (requests.ConnectionError, requests.Timeout):
                if attempt >= retries:
                    raise
            except CrowdPlatformError as exc:
                if exc.status < 500 or attempt >= retries:
                    raise
            time.sleep(min(0.5 * 2**attempt, 5.0))
        raise AssertionError("unreachable")  # pragma: no cover

    def _with_file(
        self,
        method: str,
        path: str,
        field: str,
        file: str | Path | BinaryIO,
        *,
        data: Any,
    ) -> Any:
        if isinstance(file, str | Path):
            with open(file, "rb") as handle:
                return self.request(
                    method, path, files={field: (Path(file).name, handle)}, data=data
                )
        name = Path(getattr(file, "name", "upload")).name
        return self.request(method, path, files={field: (name, file)}, data=data)

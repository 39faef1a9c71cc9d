"""Workers sign up, log in, log out and edit their profile in the browser."""

import pytest
from django.contrib.auth import get_user_model
from django.test import Client
from django.urls import reverse

pytestmark = pytest.mark.django_db


def test_signup_creates_account_and_logs_in():
    browser = Client()
    response = browser.post(
        reverse("signup"),
        {
            "username": "newbie",
            "email": "newbie@example.org",
            "display_name": "New Bee",
            "password1": "correct-Horse-battery-7",
            "password2": "correct-Horse-battery-7",
        },
        follow=True,
    )
    assert response.status_code == 200
    assert response.context["user"].username == "newbie"
    assert "Welcome, New Bee!" in response.content.decode()
    assert get_user_model().objects.get(username="newbie").profile.display_name == "New Bee"


def test_signup_refuses_weak_password_and_creates_nothing():
    response = Client().post(
        reverse("signup"),
        {"username": "weak", "password1": "12345678", "password2": "12345678"},
    )
    assert response.status_code == 200
    assert "password2" in response.context["form"].errors
    assert not get_user_model().objects.filter(username="weak").exists()


def test_signup_is_csrf_protected():
    browser = Client(enforce_csrf_checks=True)
    response = browser.post(
        reverse("signup"),
        {
            "username": "x1",
            "password1": "correct-Horse-battery-7",
            "password2": "correct-Horse-battery-7",
        },
    )
    assert response.status_code == 403
    assert not get_user_model().objects.filter(username="x1").exists()


def test_login_and_logout(worker, password):
    browser = Client()
    response = browser.post(
        reverse("login"), {"username": worker.username, "password": password}, follow=True
    )
    assert response.context["user"].is_authenticated
    assert b"Log out" in browser.get(reverse("home")).content
    browser.post(reverse("logout"))
    assert not browser.get(reverse("home")).context["user"].is_authenticated


def test_login_with_wrong_password_fails(worker):
    response = Client().post(reverse("login"), {"username": worker.username, "password": "nope"})
    assert response.status_code == 200
    assert not response.context["user"].is_authenticated
    assert response.context["form"].errors


def test_profile_requires_login_and_saves_display_name(worker):
    browser = Client()
    assert browser.get(reverse("profile")).status_code == 302
    browser.force_login(worker)
    browser.post(reverse("profile"), {"display_name": "Alice A."})
    worker.profile.refresh_from_db()
    assert worker.profile.display_name == "Alice A."
    assert b"Alice A." in browser.get(reverse("profile")).content


def test_worker_cannot_use_the_admin(worker):
    browser = Client()
    browser.force_login(worker)
    response = browser.get("/admin/")
    assert response.status_code == 302
    assert "/admin/login/" in response["Location"]


def test_requester_can_use_the_admin_and_sees_robot_clients(db):
    from crowdplatform.accounts.services import requester_create

    requester = requester_create(username="req", password="correct-Horse-battery-7")
    browser = Client()
    browser.force_login(requester)
    assert browser.get("/admin/").status_code == 200
    assert browser.get("/admin/accounts/robotclient/").status_code == 200
    # A requester is not a superuser: user management, and workers' email addresses,
    # stay out of reach.
    assert browser.get("/admin/auth/user/add/").status_code == 403
    assert browser.get("/admin/auth/user/").status_code == 403


@pytest.mark.parametrize("url", ["/accounts/login/", "/admin/login/"])
def test_repeated_failed_logins_are_refused_even_with_the_right_password(
    settings, worker, password, url
):
    settings.LOGIN_FAILURE_LIMIT = 3
    browser = Client()
    for _ in range(2):
        response = browser.post(url, {"username": worker.username, "password": "wrong"})
        assert "Too many failed" not in response.content.decode()
    browser.post(url, {"username": worker.username, "password": "wrong"})  # the third locks
    response = browser.post(url, {"username": worker.username, "password": password})
    assert response.status_code == 429
    assert "Too many failed log-ins" in response.content.decode()
    assert not response.wsgi_request.user.is_authenticated
    # Another account from the same address is not affected.
    other = Client().post(url, {"username": "someone-else", "password": "x"})
    assert "Too many failed" not in other.content.decode()


def test_a_successful_login_clears_the_failure_count(settings, worker, password):
    settings.LOGIN_FAILURE_LIMIT = 3
    browser = Client()
    for _ in range(2):
        browser.post(reverse("login"), {"username": worker.username, "password": "wrong"})
    browser.post(reverse("login"), {"username": worker.username, "password": password})
    browser.post(reverse("logout"))
    for _ in range(2):
        browser.post(reverse("login"), {"username": worker.username, "password": "wrong"})
    response = browser.post(
        reverse("login"), {"username": worker.username, "password": password}, follow=True
    )
    assert response.context["user"].is_authenticated


@pytest.mark.parametrize("url", ["/accounts/login/", "/admin/login/"])
def test_behind_the_proxy_an_attacker_cannot_lock_the_owner_out(settings, worker, password, url):
    """Behind the TLS proxy every request comes from the proxy's address; the client's is
    the last one the proxy appended to X-Forwarded-For. An attacker guessing at alice's
    password from elsewhere locks only themselves out."""
    settings.LOGIN_FAILURE_LIMIT = 3
    settings.TRUSTED_PROXY_COUNT = 1
    if url.startswith("/admin/"):
        worker.is_staff = True  # the admin's log-in is for staff
        worker.save(update_fields=["is_staff"])
    proxy = {"REMOTE_ADDR": "10.0.0.2"}
    # the attacker also claims to be alice's address: only the entry the proxy added counts
    attacker = Client(HTTP_X_FORWARDED_FOR="198.51.100.7, 203.0.113.9", **proxy)
    for _ in range(5):
        attacker.post(url, {"username": worker.username, "password": "guess"})
    refused = attacker.post(url, {"username": worker.username, "password": password})
    assert refused.status_code == 429
    owner = Client(HTTP_X_FORWARDED_FOR="198.51.100.7", **proxy)
    response = owner.post(url, {"username": worker.username, "password": password})
    assert response.status_code == 302, response.content.decode()[:300]


def test_failures_are_counted_in_the_database_for_every_process(settings, worker):
    from axes.models import AccessAttempt

    settings.LOGIN_FAILURE_LIMIT = 5
    Client().post("/accounts/login/", {"username": worker.username, "password": "wrong"})
    attempt = AccessAttempt.objects.get(username=worker.username)
    assert attempt.failures_since_start == 1


def test_sign_up_is_throttled_per_address(settings):
    """A script that makes accounts from one address gets a 429 after the hourly limit
    (it made 20 in 9 s before); another address is not affected."""
    from django.contrib.auth import get_user_model

    settings.SIGNUP_LIMIT_PER_HOUR = 3
    codes = []
    for i in range(5):
        response = Client(REMOTE_ADDR="192.0.2.10").post(
            reverse("signup"),
            {"username": f"bot{i}", "password1": "a-Long-passw0rd", "password2": "a-Long-passw0rd"},
        )
        codes.append(response.status_code)
    assert codes == [302, 302, 302, 429, 429]
    assert "Too many new accounts" in response.content.decode()
    assert get_user_model().objects.filter(username__startswith="bot").count() == 3
    other = Client(REMOTE_ADDR="198.51.100.20").post(
        reverse("signup"),
        {"username": "person", "password1": "a-Long-passw0rd", "password2": "a-Long-passw0rd"},
    )
    assert other.status_code == 302

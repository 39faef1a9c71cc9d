import pytest

from tests.e2e.conftest import login

pytestmark = [pytest.mark.e2e, pytest.mark.django_db(transaction=True)]


def test_sign_up_log_out_and_log_in_again_in_a_real_browser(page):
    page.goto("/")
    page.click("text=Sign up")
    page.fill("input[name=username]", "browser-bee")
    page.fill("input[name=display_name]", "Browser Bee")
    page.fill("input[name=password1]", "correct-Horse-battery-7")
    page.fill("input[name=password2]", "correct-Horse-battery-7")
    page.click("button[type=submit]")
    assert page.locator("h1").inner_text() == "Browser Bee"
    page.click("text=Log out")
    assert page.locator("text=Log in").first.is_visible()
    login(page, "browser-bee", "correct-Horse-battery-7")
    assert page.locator(".who").inner_text() == "Browser Bee"

"""Every application setting is declared once, documented, validated and read at call time."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from django.conf import settings
from django.core.checks import run_checks

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "settings.md"


def test_docs_settings_md_is_the_table_of_the_declarations():
    env = {k: v for k, v in os.environ.items() if k not in {d.env for d in settings.APP_SETTINGS}}
    env.pop("DJANGO_ENV", None)
    table = subprocess.run(
        [sys.executable, "manage.py", "settings_doc"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    text = DOC.read_text()
    generated = text.split("<!-- generated: python manage.py settings_doc -->\n", 1)[1]
    generated = generated.split("<!-- end generated -->", 1)[0]
    assert generated == table, "docs/settings.md is stale: regenerate it with settings_doc"
    documented = set(re.findall(r"^\| `([A-Z0-9_]+)` \|", generated, re.M))
    declared = {d.name for d in settings.APP_SETTINGS}
    assert documented == declared


def test_no_module_reads_a_setting_with_a_private_default():
    """``getattr(settings, NAME, default)`` outside settings.py would be a second default."""
    offenders = []
    for package in ("crowdplatform", "hits", "tilegame", "robots"):
        for path in (ROOT / package).rglob("*.py"):
            if re.search(r"getattr\(settings,\s*[^,()]+,", path.read_text()):
                offenders.append(str(path.relative_to(ROOT)))
    assert offenders == []


def test_a_bad_override_is_reported_by_the_system_check(settings):
    settings.TILEGAME_MAX_REFUSALS = 0
    settings.API_THROTTLE_ROBOT = "lots"
    messages = {e.msg for e in run_checks() if e.id == "core.E002"}
    assert any("TILEGAME_MAX_REFUSALS must be at least 1" in m for m in messages)
    assert any("not a rate" in m for m in messages)


def test_a_bad_environment_value_stops_the_process_naming_the_variable():
    env = {**os.environ, "TILEGAME_ACTION_BURST": "many"}
    result = subprocess.run(
        [sys.executable, "-c", "import crowdplatform.settings"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )
    assert result.returncode != 0 and "TILEGAME_ACTION_BURST must be int" in result.stderr


def test_an_override_applies_at_call_time(settings):
    from tilegame import conf

    settings.TILEGAME_MAX_REFUSALS = 3
    assert conf.max_refusals() == 3

"""The settings contract: environment only; production refuses to start without a key."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


REDIS = os.environ.get("REDIS_URL") or "redis://127.0.0.1:6379/15"


def run_django(env_overrides: dict[str, str | None], *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("DJANGO_")}
    if env_overrides.get("DJANGO_ENV") == "production":
        env.setdefault("REDIS_URL", REDIS)  # connects lazily: check needs no server
    env.update(env_overrides)
    for name in [k for k, v in env.items() if v is None]:
        del env[name]
    return subprocess.run(
        [sys.executable, "manage.py", *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_production_without_secret_key_refuses_to_start():
    result = run_django({"DJANGO_ENV": "production"}, "check")
    assert result.returncode != 0
    assert "DJANGO_SECRET_KEY is not set" in result.stderr


def test_production_settings_pass_the_deploy_check():
    result = run_django(
        {
            "DJANGO_ENV": "production",
            "DJANGO_SECRET_KEY": "test-" + "k9Xw2Lq7Zr" * 6,
            "DJANGO_ALLOWED_HOSTS": "crowd.example.org",
        },
        "check",
        "--deploy",
        "--fail-level",
        "WARNING",
    )
    assert result.returncode == 0, result.stderr


def test_unknown_environment_name_is_refused():
    result = run_django({"DJANGO_ENV": "staging"}, "check")
    assert result.returncode != 0
    assert "DJANGO_ENV must be" in result.stderr


@pytest.mark.django_db
def test_migrations_are_complete():
    from django.core.management import call_command

    call_command("makemigrations", "--check", "--dry-run", verbosity=0)


def test_development_default_is_embedded(settings):
    if os.environ.get("DATABASE_URL"):
        pytest.skip("DATABASE_URL is set: this run uses PostgreSQL")
    assert settings.DATABASES["default"]["ENGINE"] == "django.db.backends.sqlite3"


def test_production_refuses_the_example_secret_key():
    example = next(
        line.split("=", 1)[1]
        for line in (ROOT / ".env.example").read_text().splitlines()
        if line.startswith("DJANGO_SECRET_KEY=")
    )
    result = run_django(
        {"DJANGO_ENV": "production", "DJANGO_SECRET_KEY": example, "DJANGO_ALLOWED_HOSTS": "a.org"},
        "check",
    )
    assert result.returncode != 0
    assert ".env.example value" in result.stderr


def test_production_refuses_to_start_without_redis():
    result = run_django(
        {
            "DJANGO_ENV": "production",
            "DJANGO_SECRET_KEY": "test-" + "k9Xw2Lq7Zr" * 6,
            "DJANGO_ALLOWED_HOSTS": "crowd.example.org",
            "REDIS_URL": None,
        },
        "check",
    )
    assert result.returncode != 0
    assert "REDIS_URL is not set" in result.stderr


def test_media_storage_is_local_or_s3_and_s3_uses_the_presigning_backend():
    code = (
        "import crowdplatform.settings as s; "
        "print(s.MEDIA_STORAGE, s.STORAGES['default']['BACKEND'], s.MEDIA_URL)"
    )
    base = {
        "DJANGO_ENV": "production",
        "DJANGO_SECRET_KEY": "test-" + "k9Xw2Lq7Zr" * 6,
        "DJANGO_ALLOWED_HOSTS": "a.org",
        "REDIS_URL": REDIS,
    }
    env = {
        k: v
        for k, v in os.environ.items()
        if not k.startswith(("DJANGO_", "MEDIA_", "AWS_", "SERVE_"))
    }

    def run(**extra):
        result = subprocess.run(
            [sys.executable, "-c", code],
            env={**env, **base, **extra},
            capture_output=True,
            text=True,
            cwd=ROOT,
        )
        assert result.returncode == 0, result.stderr
        return result.stdout.split()

    assert run() == ["local", "django.core.files.storage.FileSystemStorage", "media/"]
    assert run(MEDIA_STORAGE="s3", MEDIA_BASE_URL="https://media.a.org/media/") == [
        "s3",
        "crowdplatform.core.storage.MediaS3Storage",
        "https://media.a.org/media/",
    ]

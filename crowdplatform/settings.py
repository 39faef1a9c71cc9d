"""The one settings module, driven only by environment variables.

With nothing set it is the embedded, demo-friendly default: SQLite under ``var/``,
local-memory cache, Celery tasks run eagerly in-process, DEBUG on.

Environment contract
--------------------
DJANGO_ENV            ``development`` (default) or ``production``.
DJANGO_SECRET_KEY     required in production; production refuses to start without it.
DATABASE_URL          e.g. ``postgres://user@host:5432/db``; default SQLite under var/.
REDIS_URL             unset: local-memory cache and eager tasks; set: Redis cache and
                      Celery broker.
DJANGO_ALLOWED_HOSTS  comma-separated host names.
DJANGO_DEBUG          override DEBUG (``1``/``0``); defaults to on in development only.
MEDIA_ROOT            where uploads are stored (MEDIA_STORAGE=local); default var/media.
API_THROTTLE_ANON / API_THROTTLE_USER   DRF throttle rates, e.g. ``100/min``.
"""

from __future__ import annotations

import os
from pathlib import Path

import dj_database_url
from django.core.exceptions import ImproperlyConfigured

from crowdplatform.core.declare import Setting, bind

BASE_DIR = Path(__file__).resolve().parent.parent
VAR_DIR = Path(os.environ.get("VAR_DIR", BASE_DIR / "var"))


def env_bool(name: str, default: bool) -> bool:
    value = os.environ.get(name)
    if value is None or value == "":
        return default
    return value.strip().lower() in {"1", "true", "yes", "on"}


def env_list(name: str, default: str = "") -> list[str]:
    return [item.strip() for item in os.environ.get(name, default).split(",") if item.strip()]


DJANGO_ENV = os.environ.get("DJANGO_ENV", "development").strip().lower()
if DJANGO_ENV not in {"development", "production"}:
    raise ImproperlyConfigured(
        f"DJANGO_ENV must be 'development' or 'production', not {DJANGO_ENV!r}"
    )
PRODUCTION = DJANGO_ENV == "production"

SECRET_KEY = os.environ.get("DJANGO_SECRET_KEY", "")
if not SECRET_KEY:
    if PRODUCTION:
        raise ImproperlyConfigured(
            "DJANGO_SECRET_KEY is not set: production refuses to start without a secret key."
        )
    SECRET_KEY = "development-only-insecure-key-never-use-in-production-0123456789"  # noqa: S105

if PRODUCTION and SECRET_KEY.startswith("change-me"):
    raise ImproperlyConfigured("DJANGO_SECRET_KEY is still the .env.example value: set a real one.")

DEBUG = env_bool("DJANGO_DEBUG", not PRODUCTION)
ALLOWED_HOSTS = env_list(
    "DJANGO_ALLOWED_HOSTS", "" if PRODUCTION else "127.0.0.1,localhost,testserver,[::1]"
)
CSRF_TRUSTED_ORIGINS = env_list("DJANGO_CSRF_TRUSTED_ORIGINS")

# --- Application settings ---------------------------------------------------------------
# Every setting the platform's own code reads, declared once: type, default, bounds, the
# environment variable an operator sets. docs/settings.md is their table (a test keeps it
# in step); the system check crowdplatform.core.checks validates the values in force.
_rate = r"^\d+/(s|sec|second|m|min|minute|h|hour|d|day)$"


def _rate_check(value: str) -> str | None:
    import re

    return None if re.match(_rate, value) else f"{value!r} is not a rate such as 120/min"


def _media_url_check(value: str) -> str | None:
    from urllib.parse import urlsplit

    if not value:
        return None
    if not value.endswith("/") or not value.startswith(("/", "http://", "https://")):
        return f"{value!r} is not a /path/ or an http(s) URL ending in /"
    if not urlsplit(value).path.strip("/"):
        return f"{value!r} needs a path of its own, e.g. https://media.example.org/media/"
    return None


APP_SETTINGS: list[Setting] = [
    # requests and the API
    Setting(
        "REQUEST_MAX_BODY_BYTES",
        int,
        None,
        "Largest request body; a larger declared body is a 413 before any view reads it. Empty: the larger of the JSON and image limits plus 1 MiB (13 MiB).",
        env="REQUEST_MAX_BODY_BYTES",
        minimum=1024,
        nullable=True,
        group="Requests and API",
    ),
    Setting(
        "API_THROTTLE_ANON",
        str,
        "120/min",
        "Requests per anonymous address.",
        env="API_THROTTLE_ANON",
        validate=_rate_check,
        group="Requests and API",
    ),
    Setting(
        "API_THROTTLE_USER",
        str,
        "6000/min",
        "Requests per signed-in person.",
        env="API_THROTTLE_USER",
        validate=_rate_check,
        group="Requests and API",
    ),
    Setting(
        "API_THROTTLE_ROBOT",
        str,
        "6000/min",
        "Requests per robot client (each robot its own bucket, apart from its owner's).",
        env="API_THROTTLE_ROBOT",
        validate=_rate_check,
        group="Requests and API",
    ),
    Setting(
        "LOGIN_FAILURE_LIMIT",
        int,
        10,
        "Failed log-ins per account and address before both are locked (django-axes).",
        env="LOGIN_FAILURE_LIMIT",
        minimum=1,
        group="Requests and API",
    ),
    Setting(
        "TRUSTED_PROXY_COUNT",
        int,
        0,
        "Proxies in front of the app that append to X-Forwarded-For (the client address for "
        "log-in protection is the one the outermost trusted proxy saw); 0: REMOTE_ADDR.",
        env="TRUSTED_PROXY_COUNT",
        minimum=0,
        maximum=5,
        group="Requests and API",
    ),
    Setting(
        "SIGNUP_LIMIT_PER_HOUR",
        int,
        5,
        "New accounts per client address and hour (a scripted sign-up wave gets a 429).",
        env="SIGNUP_LIMIT_PER_HOUR",
        minimum=1,
        group="Requests and API",
    ),
    Setting(
        "LOGIN_FAILURE_WINDOW",
        int,
        900,
        "Seconds a locked account and address stay locked.",
        env="LOGIN_FAILURE_WINDOW",
        minimum=1,
        group="Requests and API",
    ),
    # images
    Setting(
        "MEDIA_STORAGE",
        str,
        "local",
        "Where uploads are stored: 'local' (MEDIA_ROOT, served by Django to signed URLs only) or 's3' (an S3-compatible service such as MinIO, read through presigned URLs).",
        env="MEDIA_STORAGE",
        choices=("local", "s3"),
        group="Images",
    ),
    Setting(
        "MEDIA_BASE_URL",
        str,
        "",
        "Where media URLs point with local storage. Empty: /media/ on this site; in production a host of its own, e.g. https://media.example.org/media/ (its proxy passes it to this app; docs/deploy.md).",
        env="MEDIA_BASE_URL",
        validate=_media_url_check,
        group="Images",
    ),
    Setting(
        "MEDIA_URL_EXPIRY_SECONDS",
        int,
        3600,
        "Lifetime of a signed media URL (robot images, HIT pages, game atlases); each is valid this long at least, 1.5 times this at most.",
        env="MEDIA_URL_EXPIRY_SECONDS",
        minimum=60,
        maximum=7 * 86400,
        group="Images",
    ),
    Setting(
        "AWS_STORAGE_BUCKET_NAME",
        str,
        "crowdplatform-media",
        "S3 bucket of the uploads (MEDIA_STORAGE=s3).",
        env="AWS_STORAGE_BUCKET_NAME",
        group="Images",
    ),
    Setting(
        "AWS_S3_ENDPOINT_URL",
        str,
        "",
        "S3 endpoint the app uploads to, e.g. http://minio:9000; empty: AWS S3.",
        env="AWS_S3_ENDPOINT_URL",
        group="Images",
    ),
    Setting(
        "MEDIA_S3_PUBLIC_ENDPOINT_URL",
        str,
        "",
        "S3 endpoint that browsers and robots reach, which presigned URLs name (a media host of its own, e.g. https://media.example.org); empty: AWS_S3_ENDPOINT_URL.",
        env="MEDIA_S3_PUBLIC_ENDPOINT_URL",
        group="Images",
    ),
    Setting(
        "AWS_S3_REGION_NAME",
        str,
        "",
        "S3 region; empty: boto3's default (us-east-1 for presigning).",
        env="AWS_S3_REGION_NAME",
        group="Images",
    ),
    Setting(
        "AWS_ACCESS_KEY_ID",
        str,
        "",
        "S3 access key; empty: boto3's own lookup (instance role, ~/.aws).",
        env="AWS_ACCESS_KEY_ID",
        group="Images",
    ),
    Setting(
        "AWS_SECRET_ACCESS_KEY",
        str,
        "",
        "S3 secret key, with AWS_ACCESS_KEY_ID.",
        env="AWS_SECRET_ACCESS_KEY",
        group="Images",
    ),
    Setting(
        "MEDIA_MAX_IMAGE_BYTES",
        int,
        10 * 1024 * 1024,
        "Largest image upload in bytes.",
        env="MEDIA_MAX_IMAGE_BYTES",
        minimum=1,
        group="Images",
    ),
    Setting(
        "MEDIA_MAX_IMAGE_PIXELS",
        int,
        40_000_000,
        "Most pixels (width × height) of an uploaded image.",
        env="MEDIA_MAX_IMAGE_PIXELS",
        minimum=1,
        group="Images",
    ),
    Setting(
        "MEDIA_MAX_IMAGE_SIDE",
        int,
        12_000,
        "Longest side of an uploaded image in pixels.",
        env="MEDIA_MAX_IMAGE_SIDE",
        minimum=1,
        group="Images",
    ),
    # webhooks
    Setting(
        "WEBHOOK_TIMEOUT",
        float,
        10.0,
        "Seconds one webhook POST may take.",
        env="WEBHOOK_TIMEOUT",
        minimum=0.1,
        maximum=120,
        group="Webhooks",
    ),
    Setting(
        "WEBHOOK_MAX_RETRIES",
        int,
        8,
        "Retries of a failing delivery (exponential backoff, at most 10 min apart) before it is failed.",
        env="WEBHOOK_MAX_RETRIES",
        minimum=0,
        maximum=30,
        group="Webhooks",
    ),
    Setting(
        "WEBHOOK_SWEEP_SECONDS",
        float,
        60.0,
        "Beat period of the sweeper that re-enqueues pending deliveries whose enqueue or worker was lost; also how old such a delivery must be.",
        env="WEBHOOK_SWEEP_SECONDS",
        minimum=1,
        group="Webhooks",
    ),
    Setting(
        "WEBHOOK_ALLOW_PRIVATE_HOSTS",
        bool,
        not PRODUCTION,
        "Allow callback URLs on private addresses.",
        env="WEBHOOK_ALLOW_PRIVATE_HOSTS",
        group="Webhooks",
        default_doc="on in development, off in production",
    ),
    # labels
    Setting(
        "LABELS_ACTIVE_MINUTES",
        float,
        5.0,
        "A player counts as active this long after their last match or move (eq. 1's players).",
        env="LABELS_ACTIVE_MINUTES",
        minimum=0.1,
        group="Labels",
    ),
    Setting(
        "LABELS_MAX_MATCHES_PER_PLAYER",
        int,
        1,
        "Matches one player may add to one label, whatever the number of sessions "
        "(empty: no cap, as in seed 001).",
        env="LABELS_MAX_MATCHES_PER_PLAYER",
        minimum=1,
        nullable=True,
        group="Labels",
    ),
    Setting(
        "LABELS_PROBATION_HONEYPOTS",
        int,
        3,
        "Honeypots a new player must have matched before their matches weigh anything.",
        env="LABELS_PROBATION_HONEYPOTS",
        minimum=0,
        group="Labels",
    ),
    Setting(
        "LABELS_PROBATION_RELIABILITY",
        float,
        0.7,
        "Honeypot reliability, (right + 1) / (seen + 2), a player needs for their matches "
        "to weigh anything.",
        env="LABELS_PROBATION_RELIABILITY",
        minimum=0.0,
        maximum=1.0,
        group="Labels",
    ),
    Setting(
        "LABELS_SKILL_REFRESH_SECONDS",
        float,
        300.0,
        "Beat period of the worker-skill refresh (Dawid-Skene over game matches and "
        "honeypots, HIT gold).",
        env="LABELS_SKILL_REFRESH_SECONDS",
        minimum=10,
        group="Labels",
    ),
    Setting(
        "LABELS_CM_ESTIMATE_SECONDS",
        float,
        300.0,
        "Beat period of the c_m re-estimation.",
        env="LABELS_CM_ESTIMATE_SECONDS",
        minimum=10,
        group="Labels",
    ),
    Setting(
        "LABELS_CM_MIN_MATCHES",
        int,
        20,
        "Matches needed before a live c_m replaces the paper's 0.0241 s⁻¹.",
        env="LABELS_CM_MIN_MATCHES",
        minimum=1,
        group="Labels",
    ),
    Setting(
        "LABELS_CM_WINDOW_MINUTES",
        float,
        5.0,
        "Length of one observation window for c_m.",
        env="LABELS_CM_WINDOW_MINUTES",
        minimum=0.1,
        group="Labels",
    ),
    Setting(
        "LABELS_CM_WINDOWS",
        int,
        12,
        "Observation windows used for c_m.",
        env="LABELS_CM_WINDOWS",
        minimum=1,
        group="Labels",
    ),
    # the game
    Setting(
        "TILEGAME_ATTRIBUTES_PER_GAME",
        int,
        5,
        "a_g: attributes per session (seed 001 §4.1); also what the ETA assumes.",
        env="TILEGAME_ATTRIBUTES_PER_GAME",
        minimum=1,
        maximum=20,
        group="Game",
    ),
    Setting(
        "TILEGAME_IMAGES_PER_ATTRIBUTE",
        int,
        5,
        "Known images per attribute in a session.",
        env="TILEGAME_IMAGES_PER_ATTRIBUTE",
        minimum=1,
        maximum=50,
        group="Game",
    ),
    Setting(
        "TILEGAME_REQUESTS_PER_GAME",
        int,
        2,
        "Open label requests per session.",
        env="TILEGAME_REQUESTS_PER_GAME",
        minimum=0,
        maximum=20,
        group="Game",
    ),
    Setting(
        "TILEGAME_HONEYPOTS_PER_GAME",
        int,
        2,
        "Honeypots (held-back ground truth shown as unknown) per session of a player past "
        "the training levels; request slots left empty are filled with more.",
        env="TILEGAME_HONEYPOTS_PER_GAME",
        minimum=1,
        maximum=20,
        group="Game",
    ),
    Setting(
        "TILEGAME_HONEYPOTS_IN_TRAINING",
        int,
        1,
        "Honeypots per session that starts on a training level (a new player's).",
        env="TILEGAME_HONEYPOTS_IN_TRAINING",
        minimum=1,
        maximum=20,
        group="Game",
    ),
    Setting(
        "TILEGAME_HONEYPOT_SHARE",
        float,
        0.25,
        "Share of each attribute's ground truth held back for honeypots (never shown as a "
        "known tile): ceil(share x n), at least 1 and at most n - 1.",
        env="TILEGAME_HONEYPOT_SHARE",
        minimum=0.0,
        maximum=0.9,
        group="Game",
    ),
    Setting(
        "TILEGAME_MIN_ATTRIBUTES",
        int,
        2,
        "Playable attributes a group needs.",
        env="TILEGAME_MIN_ATTRIBUTES",
        minimum=1,
        group="Game",
    ),
    Setting(
        "TILEGAME_TILE_SIZE",
        int,
        128,
        "Atlas tile side in pixels.",
        env="TILEGAME_TILE_SIZE",
        minimum=16,
        maximum=512,
        group="Game",
    ),
    Setting(
        "TILEGAME_ACTIONS_PER_SECOND",
        float,
        3.0,
        "Move budget (token bucket): actions per second it refills, up to the burst.",
        env="TILEGAME_ACTIONS_PER_SECOND",
        minimum=0.1,
        group="Game",
    ),
    Setting(
        "TILEGAME_ACTION_BURST",
        int,
        40,
        "Move budget: the most actions a session may send at once (idle time is not banked).",
        env="TILEGAME_ACTION_BURST",
        minimum=0,
        group="Game",
    ),
    Setting(
        "TILEGAME_MAX_ACTIONS_PER_BATCH",
        int,
        500,
        "Actions in one submission (a 400 above).",
        env="TILEGAME_MAX_ACTIONS_PER_BATCH",
        minimum=1,
        group="Game",
    ),
    Setting(
        "TILEGAME_MAX_REFUSALS",
        int,
        10,
        "Refused submissions before the session closes.",
        env="TILEGAME_MAX_REFUSALS",
        minimum=1,
        group="Game",
    ),
    Setting(
        "TILEGAME_START_LEVEL_CAP",
        int,
        3,
        "A session starts at min(highest level reached, cap).",
        env="TILEGAME_START_LEVEL_CAP",
        minimum=1,
        group="Game",
    ),
    Setting(
        "TILEGAME_LEVEL_XP",
        int,
        100,
        "XP for clearing a level (plus the points).",
        env="TILEGAME_LEVEL_XP",
        minimum=0,
        group="Game",
    ),
    # HITs
    Setting(
        "HITS_BEAT_SECONDS",
        float,
        60.0,
        "Beat period of assignment expiry, auto-approval and campaign lifetimes.",
        env="HITS_BEAT_SECONDS",
        minimum=1,
        group="HITs",
    ),
    Setting(
        "SUPERVISION_GRADE_SPREAD",
        float,
        4.0,
        "Adjudication queue: a grade HIT is listed when some item's grades spread more than this.",
        env="SUPERVISION_GRADE_SPREAD",
        minimum=0,
        maximum=9,
        group="HITs",
    ),
    Setting(
        "SUPERVISION_MIN_IOU",
        float,
        0.6,
        "Adjudication queue: an outline HIT is listed when a consensus object's agreement "
        "(mean IoU) is below this, or an object was outlined by one worker only.",
        env="SUPERVISION_MIN_IOU",
        minimum=0,
        maximum=1,
        group="HITs",
    ),
    Setting(
        "SUPERVISION_MIN_ARI",
        float,
        0.5,
        "Adjudication queue: a group HIT is listed when its answers' mean adjusted Rand "
        "index with the clustering is below this.",
        env="SUPERVISION_MIN_ARI",
        minimum=-1,
        maximum=1,
        group="HITs",
    ),
    Setting(
        "SUPERVISION_MIN_POSTERIOR",
        float,
        0.8,
        "Adjudication queue: a categorical HIT is listed when the posterior of its most "
        "likely answer is below this.",
        env="SUPERVISION_MIN_POSTERIOR",
        minimum=0,
        maximum=1,
        group="HITs",
    ),
    Setting(
        "PIPELINE_SWEEP_SECONDS",
        float,
        120.0,
        "Beat period of the pipeline sweeper (advances outline -> group -> done pipelines "
        "whose stage is complete, so a lost task loses nothing).",
        env="PIPELINE_SWEEP_SECONDS",
        minimum=1,
        group="HITs",
    ),
    Setting(
        "MTURK_SUBMIT_HOSTS",
        list,
        ["https://www.mturk.com", "https://workersandbox.mturk.com"],
        "Origins the MTurk page may post answers back to.",
        env="MTURK_SUBMIT_HOSTS",
        group="HITs",
    ),
    Setting(
        "MTURK_BASE_URL",
        str,
        "",
        "This site's public https URL, for mturk_publish's ExternalQuestion.",
        env="MTURK_BASE_URL",
        group="HITs",
    ),
    # learning
    Setting(
        "IMITATION_TRAIN_THROTTLE",
        str,
        "12/hour",
        "Training requests per caller.",
        env="IMITATION_TRAIN_THROTTLE",
        validate=_rate_check,
        group="Learning",
    ),
    Setting(
        "IMITATION_TRAIN_TIME_LIMIT",
        int,
        600,
        "Seconds one goal-model training may run (hard limit; the soft one is 30 s less).",
        env="IMITATION_TRAIN_TIME_LIMIT",
        minimum=60,
        group="Learning",
    ),
    Setting(
        "IMITATION_LEARNED_DIFFICULTY",
        bool,
        True,
        "Let the d candidate of an imitation request use the robot's learned difficulty when it beat the hand-set d on held-out builds (lower log-loss and higher AUC); off: always the hand-set d.",
        env="IMITATION_LEARNED_DIFFICULTY",
        group="Learning",
    ),
    Setting(
        "IMITATION_ADVANCE_SECONDS",
        float,
        15.0,
        "Beat period of the task that moves open imitation requests on (approves answers, posts rate HITs, trains, finds candidates, notes finished builds).",
        env="IMITATION_ADVANCE_SECONDS",
        minimum=1,
        group="Learning",
    ),
    # robot jobs
    Setting(
        "ROBOT_JOB_LEASE_SECONDS",
        int,
        300,
        "Lease of a claimed robot job when the claim names none; each progress report renews it. A job whose lease runs out goes back to pending.",
        env="ROBOT_JOB_LEASE_SECONDS",
        minimum=5,
        maximum=86400,
        group="Robot jobs",
    ),
    Setting(
        "ROBOT_JOB_MAX_LEASE_SECONDS",
        int,
        3600,
        "Longest lease a robot may ask for in a claim (a 400 above).",
        env="ROBOT_JOB_MAX_LEASE_SECONDS",
        minimum=5,
        maximum=7 * 86400,
        group="Robot jobs",
    ),
    Setting(
        "ROBOT_JOB_MAX_ATTEMPTS",
        int,
        5,
        "Claims of one job: once its lease has run out this many times the job is failed instead of pending again.",
        env="ROBOT_JOB_MAX_ATTEMPTS",
        minimum=1,
        maximum=100,
        group="Robot jobs",
    ),
    Setting(
        "ROBOT_JOB_SWEEP_SECONDS",
        float,
        30.0,
        "Beat period of the task that returns robot jobs with an expired lease to pending.",
        env="ROBOT_JOB_SWEEP_SECONDS",
        minimum=5,
        group="Robot jobs",
    ),
]
bind(APP_SETTINGS, globals())

INSTALLED_APPS = [
    "django.contrib.admin",
    "django.contrib.auth",
    "django.contrib.contenttypes",
    "django.contrib.sessions",
    "django.contrib.messages",
    "whitenoise.runserver_nostatic",
    "django.contrib.staticfiles",
    "rest_framework",
    "drf_spectacular",
    "drf_spectacular_sidecar",
    "axes",
    "crowdplatform",
    "crowdplatform.accounts",
    "crowdplatform.media",
    "crowdplatform.webhooks",
    "crowdplatform.labels",
    "hits",
    "tilegame",
    "robots.learning",
    "robots.jobs",
]

MIDDLEWARE = [
    "django.middleware.security.SecurityMiddleware",
    "whitenoise.middleware.WhiteNoiseMiddleware",
    "django.contrib.sessions.middleware.SessionMiddleware",
    "django.middleware.common.CommonMiddleware",
    "django.middleware.csrf.CsrfViewMiddleware",
    "django.contrib.auth.middleware.AuthenticationMiddleware",
    "django.contrib.messages.middleware.MessageMiddleware",
    "django.middleware.clickjacking.XFrameOptionsMiddleware",
    "crowdplatform.middleware.ApiJsonErrorsMiddleware",
    "axes.middleware.AxesMiddleware",
]

ROOT_URLCONF = "crowdplatform.urls"
WSGI_APPLICATION = "crowdplatform.wsgi.application"
ASGI_APPLICATION = "crowdplatform.asgi.application"

TEMPLATES = [
    {
        "BACKEND": "django.template.backends.django.DjangoTemplates",
        "DIRS": [BASE_DIR / "templates"],
        "APP_DIRS": True,
        "OPTIONS": {
            "context_processors": [
                "django.template.context_processors.request",
                "django.contrib.auth.context_processors.auth",
                "django.contrib.messages.context_processors.messages",
                "crowdplatform.accounts.context_processors.roles",
                "crowdplatform.accounts.context_processors.navigation",
            ],
        },
    },
]

DATABASE_URL = os.environ.get("DATABASE_URL", "")
if DATABASE_URL:
    # Persistent connections are checked before reuse: a backend terminated (a failover,
    # pg_terminate_backend, an idle timeout) costs a reconnect, not a 500.
    DATABASES = {
        "default": dj_database_url.parse(DATABASE_URL, conn_max_age=60, conn_health_checks=True)
    }
else:
    DATABASES = {
        "default": {
            "ENGINE": "django.db.backends.sqlite3",
            "NAME": VAR_DIR / "db.sqlite3",
            "OPTIONS": {"timeout": 20},
        }
    }
DEFAULT_AUTO_FIELD = "django.db.models.BigAutoField"

AUTH_PASSWORD_VALIDATORS = [
    {"NAME": "django.contrib.auth.password_validation.UserAttributeSimilarityValidator"},
    {"NAME": "django.contrib.auth.password_validation.MinimumLengthValidator"},
    {"NAME": "django.contrib.auth.password_validation.CommonPasswordValidator"},
    {"NAME": "django.contrib.auth.password_validation.NumericPasswordValidator"},
]
# Log-in protection (django-axes, see crowdplatform.accounts.lockout).
AUTHENTICATION_BACKENDS = [
    "crowdplatform.accounts.lockout.LoginProtectionBackend",
    "django.contrib.auth.backends.ModelBackend",
]
AXES_FAILURE_LIMIT = "crowdplatform.accounts.lockout.failure_limit"
AXES_COOLOFF_TIME = "crowdplatform.accounts.lockout.cool_off"
AXES_LOCKOUT_PARAMETERS = [["username", "ip_address"]]
AXES_RESET_ON_SUCCESS = True
AXES_LOCKOUT_CALLABLE = "crowdplatform.accounts.lockout.locked_out"
AXES_CLIENT_IP_CALLABLE = "crowdplatform.accounts.lockout.client_address"
AXES_VERBOSE = False
AXES_ENABLE_ADMIN = False  # our own admin for lock-outs: crowdplatform.accounts.admin
LOGIN_URL = "login"
LOGIN_REDIRECT_URL = "home"
LOGOUT_REDIRECT_URL = "home"

LANGUAGE_CODE = "en-us"
TIME_ZONE = "UTC"
USE_I18N = True
USE_TZ = True

STATIC_URL = "static/"
STATIC_ROOT = Path(os.environ.get("STATIC_ROOT", VAR_DIR / "staticfiles"))
STATICFILES_DIRS = [BASE_DIR / "static"]
# Uploads (declared above, crowdplatform.media.signing): only signed URLs fetch them.
MEDIA_URL = MEDIA_BASE_URL or "media/"  # noqa: F821  (declared in APP_SETTINGS)
MEDIA_ROOT = Path(os.environ.get("MEDIA_ROOT", VAR_DIR / "media"))
STORAGES = {
    "default": {
        "BACKEND": (
            "crowdplatform.core.storage.MediaS3Storage"
            if MEDIA_STORAGE == "s3"  # noqa: F821
            else "django.core.files.storage.FileSystemStorage"
        )
    },
    "staticfiles": {
        "BACKEND": (
            "crowdplatform.core.storage.StaticFilesStorage"
            if PRODUCTION
            else "django.contrib.staticfiles.storage.StaticFilesStorage"
        )
    },
}
DATA_UPLOAD_MAX_MEMORY_SIZE = 12 * 1024 * 1024

# Cache and Celery: Redis when REDIS_URL is set, otherwise in-process.
REDIS_URL = os.environ.get("REDIS_URL", "")
if PRODUCTION and not REDIS_URL:
    raise ImproperlyConfigured(
        "REDIS_URL is not set: production needs Redis (the Celery broker, a cache and "
        "throttles shared by every process); eager tasks and a per-process cache are for "
        "development only."
    )
if REDIS_URL:
    CACHES = {
        "default": {
            "BACKEND": "django.core.cache.backends.redis.RedisCache",
            "LOCATION": REDIS_URL,
            "KEY_PREFIX": "crowdplatform",
            # an unreachable Redis must fail fast (a 503 or a fail-open throttle), not hang
            "OPTIONS": {"socket_connect_timeout": 2, "socket_timeout": 2},
        }
    }
else:
    CACHES = {"default": {"BACKEND": "django.core.cache.backends.locmem.LocMemCache"}}

CELERY_BROKER_URL = REDIS_URL or "memory://"
CELERY_RESULT_BACKEND = REDIS_URL or "cache+memory://"
CELERY_TASK_ALWAYS_EAGER = not REDIS_URL
CELERY_TASK_EAGER_PROPAGATES = True
# The beat schedule is crowdplatform.celery.beat_schedule() (one place, periods from settings).
# A task a killed worker had taken comes back after the visibility timeout: above the longest
# task (goal-model training) and the longest retry countdown (webhooks: 10 min), and short
# enough that nothing waits an hour; lost webhook deliveries come back sooner, by the sweeper.
CELERY_TASK_MAX_COUNTDOWN = 600
CELERY_BROKER_TRANSPORT_OPTIONS = {
    "visibility_timeout": max(
        900,
        IMITATION_TRAIN_TIME_LIMIT + 120,  # noqa: F821  (declared in APP_SETTINGS)
        CELERY_TASK_MAX_COUNTDOWN + 120,
    )
}

REST_FRAMEWORK = {
    "DEFAULT_AUTHENTICATION_CLASSES": [
        "crowdplatform.accounts.authentication.RobotTokenAuthentication",
        "rest_framework.authentication.SessionAuthentication",
    ],
    "DEFAULT_PERMISSION_CLASSES": ["rest_framework.permissions.IsAuthenticated"],
    "DEFAULT_RENDERER_CLASSES": ["rest_framework.renderers.JSONRenderer"]
    + (["rest_framework.renderers.BrowsableAPIRenderer"] if DEBUG else []),
    "DEFAULT_PARSER_CLASSES": [
        # DRF's, plus a depth limit and the NUL/lone-surrogate check (core/parsers.py)
        "crowdplatform.core.parsers.JSONParser",
        "crowdplatform.core.parsers.MultiPartParser",
        "crowdplatform.core.parsers.FormParser",
    ],
    "DEFAULT_PAGINATION_CLASS": "crowdplatform.core.api.Pagination",
    "PAGE_SIZE": 50,
    "DEFAULT_THROTTLE_CLASSES": [
        # both fail open when Redis is down (docs/architecture.md, "Errors")
        "crowdplatform.accounts.throttles.AnonRateThrottle",
        "crowdplatform.accounts.throttles.CallerRateThrottle",
    ],
    "DEFAULT_THROTTLE_RATES": {
        "anon": API_THROTTLE_ANON,  # noqa: F821  (bound by bind() above)
        "user": API_THROTTLE_USER,  # noqa: F821
        "robot": API_THROTTLE_ROBOT,  # noqa: F821
    },
    "DEFAULT_SCHEMA_CLASS": "crowdplatform.core.schema.AutoSchema",  # shared error responses
    "EXCEPTION_HANDLER": "crowdplatform.core.api.exception_handler",
    "TEST_REQUEST_DEFAULT_FORMAT": "json",
}
SPECTACULAR_SETTINGS = {
    "TITLE": "crowdplatform API",
    "DESCRIPTION": (
        "Robots post work, people do it. Robot clients authenticate with "
        "`Authorization: Token <token>`; browsers with a session and CSRF token."
    ),
    "VERSION": "1.0.0",
    "SERVE_INCLUDE_SCHEMA": False,
    # Swagger UI's files are served from this site (drf-spectacular-sidecar), never a CDN.
    "SWAGGER_UI_DIST": "SIDECAR",
    "SWAGGER_UI_FAVICON_HREF": "SIDECAR",
    "REDOC_DIST": "SIDECAR",
    "COMPONENT_SPLIT_REQUEST": True,
}

# Security. Production runs behind a TLS-terminating proxy.
SECURE_PROXY_SSL_HEADER = ("HTTP_X_FORWARDED_PROTO", "https")
SESSION_COOKIE_HTTPONLY = True
X_FRAME_OPTIONS = "DENY"
SECURE_CONTENT_TYPE_NOSNIFF = True
SECURE_REFERRER_POLICY = "same-origin"
if PRODUCTION:
    SESSION_COOKIE_SECURE = True
    CSRF_COOKIE_SECURE = True
    SECURE_SSL_REDIRECT = env_bool("DJANGO_SECURE_SSL_REDIRECT", True)
    SECURE_REDIRECT_EXEMPT = [r"^healthz$"]
    SECURE_HSTS_SECONDS = int(os.environ.get("DJANGO_HSTS_SECONDS", str(60 * 60 * 24 * 365)))
    SECURE_HSTS_INCLUDE_SUBDOMAINS = env_bool("DJANGO_HSTS_INCLUDE_SUBDOMAINS", True)
    SECURE_HSTS_PRELOAD = env_bool("DJANGO_HSTS_PRELOAD", True)

LOGGING = {
    "version": 1,
    "disable_existing_loggers": False,
    "formatters": {"plain": {"format": "%(asctime)s %(levelname)s %(name)s: %(message)s"}},
    "handlers": {"console": {"class": "logging.StreamHandler", "formatter": "plain"}},
    "root": {"handlers": ["console"], "level": os.environ.get("LOG_LEVEL", "INFO")},
    "loggers": {"django.request": {"level": "ERROR"}, "axes": {"level": "WARNING"}},
}

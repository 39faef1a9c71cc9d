# crowdplatform: one image for web (gunicorn), worker and beat (Celery).
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1 \
    DJANGO_ENV=production VAR_DIR=/app/var MEDIA_ROOT=/app/media MUJOCO_GL=egl

RUN apt-get update \
 && apt-get install -y --no-install-recommends libgl1 libegl1 libglib2.0-0 curl \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /app
COPY pyproject.toml README.md ./
COPY requirements ./requirements
COPY crowdplatform ./crowdplatform
COPY hits ./hits
COPY tilegame ./tilegame
COPY robots ./robots
RUN pip install -c requirements/lock.txt .
COPY manage.py ./
COPY templates ./templates
COPY static ./static

# collectstatic needs a key at build time only; the real one comes from the environment.
RUN DJANGO_SECRET_KEY=build-only-collectstatic python manage.py collectstatic --noinput \
 && useradd --create-home --uid 10001 crowd \
 && mkdir -p /app/var /app/media && chown -R crowd /app/var /app/media
USER crowd

EXPOSE 8000
CMD ["gunicorn", "crowdplatform.wsgi", "--bind", "0.0.0.0:8000", "--workers", "3", "--timeout", "60", "--max-requests", "2000", "--max-requests-jitter", "200", "--access-logfile", "-"]

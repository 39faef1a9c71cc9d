# Production-like deployment: PostgreSQL, Redis, web (gunicorn), worker and beat (Celery).
# Copy .env.example to .env and set DJANGO_SECRET_KEY before `docker compose up -d`.
name: crowdplatform

x-app: &app
  build: .
  image: crowdplatform:latest
  env_file:
    - path: .env
      required: false
  environment:
    DJANGO_ENV: production
    DATABASE_URL: postgres://crowd:${POSTGRES_PASSWORD:-crowd}@db:5432/crowdplatform
    REDIS_URL: redis://redis:6379/0
    # One TLS proxy in front appends the client's address to X-Forwarded-For.
    TRUSTED_PROXY_COUNT: "1"
    # Uploads: until a proxy or storage service serves /media/, the app does (opt-in).
    SERVE_MEDIA: "1"
  volumes:
    - media:/app/media
  depends_on:
    db:
      condition: service_healthy
    redis:
      condition: service_healthy
  restart: unless-stopped

services:
  db:
    image: postgres:16-alpine
    environment:
      POSTGRES_DB: crowdplatform
      POSTGRES_USER: crowd
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-crowd}
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U crowd -d crowdplatform"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  redis:
    image: redis:7-alpine
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - redisdata:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  web:
    <<: *app
    command: >-
      sh -c "python manage.py migrate --noinput &&
             gunicorn crowdplatform.wsgi --bind 0.0.0.0:8000 --workers 3 --timeout 60
             --max-requests 2000 --max-requests-jitter 200 --access-logfile -"
    ports:
      - "${WEB_PORT:-8000}:8000"
    healthcheck:
      test: ["CMD", "curl", "-fsS", "-H", "X-Forwarded-Proto: https", "http://127.0.0.1:8000/healthz"]
      interval: 10s
      timeout: 5s
      retries: 10

  worker:
    <<: *app
    command: ["celery", "-A", "crowdplatform", "worker", "--loglevel=INFO", "--concurrency=2"]

  beat:
    <<: *app
    command: ["celery", "-A", "crowdplatform", "beat", "--loglevel=INFO", "--schedule=/app/var/celerybeat-schedule"]

volumes:
  pgdata:
  redisdata:
  media:

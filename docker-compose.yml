# Production-like deployment: PostgreSQL, Redis, MinIO (uploads), web (gunicorn), worker and
# beat (Celery). Copy .env.example to .env and set DJANGO_SECRET_KEY before `docker compose up -d`.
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
    # Uploads live in MinIO (S3 API), private; browsers and robots get presigned URLs
    # naming MEDIA_PUBLIC_URL, a host of its own (never the app's origin: docs/deploy.md).
    MEDIA_STORAGE: s3
    AWS_S3_ENDPOINT_URL: http://minio:9000
    MEDIA_S3_PUBLIC_ENDPOINT_URL: ${MEDIA_PUBLIC_URL:-http://localhost:9000}
    AWS_STORAGE_BUCKET_NAME: crowdplatform-media
    AWS_S3_REGION_NAME: us-east-1
    AWS_ACCESS_KEY_ID: ${MINIO_ROOT_USER:-crowdmedia}
    AWS_SECRET_ACCESS_KEY: ${MINIO_ROOT_PASSWORD:-crowdmedia-change-me}
  depends_on:
    db:
      condition: service_healthy
    redis:
      condition: service_healthy
    minio-bucket:
      condition: service_completed_successfully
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

  minio:
    image: minio/minio:RELEASE.2025-04-22T22-12-26Z
    command: ["server", "/data", "--address", ":9000", "--console-address", ":9001"]
    environment:
      MINIO_ROOT_USER: ${MINIO_ROOT_USER:-crowdmedia}
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD:-crowdmedia-change-me}
    volumes:
      - miniodata:/data
    ports:
      # the media host: put it behind its own name and TLS (e.g. https://media.example.org)
      - "${MEDIA_PORT:-9000}:9000"
    healthcheck:
      test: ["CMD", "mc", "ready", "local"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  # Creates the private bucket once (no anonymous read: objects only by presigned URL).
  minio-bucket:
    image: minio/mc:RELEASE.2025-04-16T18-13-26Z
    depends_on:
      minio:
        condition: service_healthy
    environment:
      MINIO_ROOT_USER: ${MINIO_ROOT_USER:-crowdmedia}
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD:-crowdmedia-change-me}
    entrypoint: >-
      sh -c "mc alias set local http://minio:9000 \"$$MINIO_ROOT_USER\" \"$$MINIO_ROOT_PASSWORD\" &&
             mc mb --ignore-existing local/crowdplatform-media &&
             mc anonymous set none local/crowdplatform-media"
    restart: "no"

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
  miniodata:

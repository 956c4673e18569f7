# LaneMap in production: PostGIS, Redis, MinIO (the blobs, S3's API), a one-shot migration, the
# API and one worker per queue group. Settings come from .env (see .env.example, which must set
# MINIO_ROOT_PASSWORD too); the shared volume holds each process's cache of blobs read.
x-lanemap: &lanemap
  build: .
  image: lanemap:latest
  env_file: .env
  environment:
    LANEMAP_DATABASE_URL: postgresql://lanemap:${POSTGRES_PASSWORD}@postgis:5432/lanemap
    LANEMAP_BROKER_URL: redis://redis:6379/0
    LANEMAP_DATA_DIR: /data
    LANEMAP_BLOB_STORE: s3
    LANEMAP_S3_ENDPOINT_URL: http://minio:9000
    LANEMAP_S3_ACCESS_KEY_ID: ${MINIO_ROOT_USER:-lanemap}
    LANEMAP_S3_SECRET_ACCESS_KEY: ${MINIO_ROOT_PASSWORD:?set MINIO_ROOT_PASSWORD in .env}
  volumes:
    - blobs:/data
  restart: unless-stopped

services:
  postgis:
    image: postgis/postgis:15-3.3
    environment:
      POSTGRES_USER: lanemap
      POSTGRES_DB: lanemap
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD}
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U lanemap -d lanemap"]
      interval: 5s
      timeout: 5s
      retries: 20
    restart: unless-stopped

  redis:
    image: redis:7
    # Every queued job is on disk before Redis answers: a crash loses none.
    command: ["redis-server", "--appendonly", "yes", "--appendfsync", "always"]
    volumes:
      - redisdata:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 5s
      retries: 20
    restart: unless-stopped

  minio:
    image: minio/minio
    command: ["server", "/data"]
    environment:
      MINIO_ROOT_USER: ${MINIO_ROOT_USER:-lanemap}
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD:?set MINIO_ROOT_PASSWORD in .env}
    volumes:
      - miniodata:/data
    healthcheck:
      test: ["CMD", "mc", "ready", "local"]
      interval: 5s
      timeout: 5s
      retries: 20
    restart: unless-stopped

  migrate:
    <<: *lanemap
    command: ["lanemap", "migrate"]
    restart: "no"
    depends_on:
      postgis:
        condition: service_healthy

  api:
    <<: *lanemap
    command: ["lanemap", "serve", "--no-workers", "--host", "0.0.0.0", "--port", "8000"]
    ports:
      - "${LANEMAP_PORT:-8000}:8000"
    depends_on:
      migrate:
        condition: service_completed_successfully
      redis:
        condition: service_healthy
      minio:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=3)"]
      interval: 10s
      timeout: 5s
      retries: 10

  calibration-worker:
    <<: *lanemap
    command: ["lanemap", "worker", "--queues", "calibration", "--metrics-port", "9100"]
    stop_grace_period: 5m  # a worker finishes its segment before it stops
    depends_on:
      migrate:
        condition: service_completed_successfully
      redis:
        condition: service_healthy
      minio:
        condition: service_healthy

  lane-worker:
    <<: *lanemap
    command: ["lanemap", "worker", "--queues", "lanes,map", "--metrics-port", "9100"]
    stop_grace_period: 5m
    depends_on:
      migrate:
        condition: service_completed_successfully
      redis:
        condition: service_healthy
      minio:
        condition: service_healthy

volumes:
  pgdata:
  redisdata:
  miniodata:
  blobs:

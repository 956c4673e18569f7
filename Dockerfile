# One image for every LaneMap service (api, workers, migrate); docker-compose.yml picks the
# command. PyAV's wheel bundles FFmpeg, so no system video libraries are needed.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1
WORKDIR /app

# torch first, pinned, so that the project's looser requirement does not pull another build.
# A CPU-only build needs a CPU wheel index: pass it with --build-arg PIP_INDEX_URL=...
ARG PIP_INDEX_URL
ARG PIP_EXTRA_INDEX_URL
RUN pip install torch==2.13.0

COPY pyproject.toml README.md alembic.ini ./
COPY alembic ./alembic
COPY geometry ./geometry
COPY calibration ./calibration
COPY model ./model
COPY sim ./sim
COPY mapping_service ./mapping_service
RUN pip install -e . && useradd --create-home lanemap && mkdir /data && chown lanemap /data
USER lanemap
ENV LANEMAP_DATA_DIR=/data
EXPOSE 8000
CMD ["lanemap", "serve", "--no-workers", "--host", "0.0.0.0", "--port", "8000"]

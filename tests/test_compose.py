"""docker-compose.yml (no Docker engine runs here, so it is checked as a file): the services
the architecture names, their healthchecks and order, and commands that the ``lanemap``
command really accepts, the same ones the live-service tests start."""

from __future__ import annotations

from pathlib import Path

import yaml

from mapping_service.cli.main import build_parser

REPO = Path(__file__).resolve().parents[1]


def compose() -> dict:
    return yaml.safe_load((REPO / "docker-compose.yml").read_text())


def test_the_services_and_their_healthchecks():
    services = compose()["services"]
    assert set(services) == {
        "postgis",
        "redis",
        "minio",
        "migrate",
        "api",
        "calibration-worker",
        "lane-worker",
    }
    for name in ("postgis", "redis", "minio", "api"):
        assert services[name]["healthcheck"]["test"], name
    for name in ("api", "calibration-worker", "lane-worker"):
        assert (
            services[name]["depends_on"]["migrate"]["condition"] == "service_completed_successfully"
        )
        assert services[name]["env_file"] == ".env"
        assert services[name]["environment"]["LANEMAP_BROKER_URL"].startswith("redis://redis:")
        assert services[name]["environment"]["LANEMAP_DATABASE_URL"].startswith("postgresql://")
        assert services[name]["depends_on"]["minio"]["condition"] == "service_healthy"
        assert services[name]["environment"]["LANEMAP_BLOB_STORE"] == "s3"
    assert services["migrate"]["depends_on"]["postgis"]["condition"] == "service_healthy"


def test_every_lanemap_command_parses():
    services = compose()["services"]
    parser = build_parser()
    for name in ("migrate", "api", "calibration-worker", "lane-worker"):
        cmd = services[name]["command"]
        assert cmd[0] == "lanemap"
        args = parser.parse_args(cmd[1:])
        assert callable(args.func), name
    workers = [parser.parse_args(services[n]["command"][1:])
               for n in ("calibration-worker", "lane-worker")]  # fmt: skip
    assert sorted(",".join(w.queues for w in workers).split(",")) == ["calibration", "lanes", "map"]
    assert all(w.metrics_port for w in workers)

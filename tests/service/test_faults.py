"""Faults, on the service as separate processes: the broker crashed and restarted with jobs
queued (and an upload made while it was down), the database stopped and started under load
(503 meanwhile, then answers again by itself), the same segment processed by two workers at
once, and graceful shutdown (a worker finishes its task on SIGTERM; the API finishes an
upload that is under way); and, in process, a disk that fills up during an upload (507)."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import threading
import time

import httpx
from sqlalchemy import text

from mapping_service.cli.http_client import LaneMapClient
from mapping_service.core.blob_store import LocalBlobStore
from mapping_service.core.database import make_engine
from tests.backends import missing
from tests.service.conftest import FAKE_DETECTOR, row_count
from tests.service.live import api_key, free_port, start_api, wait_for
from tests.service.private_servers import PrivatePostgres, PrivateRedis
from tests.service.test_api_upload import post

FINAL = ("mapped", "insufficient_rotation")


def _counts(env, seg_id: str) -> tuple[int, int, int]:
    """(observations, distinct (frame, lane) of them, attempts) of a segment."""
    eng = make_engine(env.database_url)
    with eng.connect() as c:
        n, distinct = c.execute(text(
            "SELECT count(*), count(DISTINCT frame_index * 1000 + lane_index) "
            "FROM lane_observations WHERE segment_id = :i"), {"i": seg_id}).one()  # fmt: skip
        attempts = c.execute(text("SELECT attempts FROM segments WHERE id = :i"), {"i": seg_id})
        attempts = attempts.scalar_one()
    eng.dispose()
    return n, distinct, attempts


def test_jobs_queued_when_the_broker_crashes_are_not_lost(live, simulated, corner, tmp_path):
    broker = PrivateRedis(tmp_path)
    broker.start()
    try:
        env = live(LANEMAP_BROKER_URL=broker.url, LANEMAP_LANE_DETECTOR_FACTORY=FAKE_DETECTOR,
                   LANEMAP_STUCK_AFTER_S="4")  # fmt: skip
        env.run("migrate")
        client = start_api(env)
        folders = [simulated.folders[0], corner, simulated.folders[1]]
        ids = [client.upload(f / "video.mp4", f / "gps.csv").json()["id"] for f in folders[:2]]
        broker.kill()  # two jobs in the queue, no worker yet
        while_down = client.upload(folders[2] / "video.mp4", folders[2] / "gps.csv")
        assert while_down.status_code == 202, while_down.text  # stored; queued later
        ids.append(while_down.json()["id"])
        broker.start()
        env.start("worker", "worker")
        for seg_id in ids:
            final = client.wait(seg_id, timeout_s=300)
            assert final["status"] in FINAL, (final, env.log("worker"))
            n, distinct, _ = _counts(env, seg_id)
            assert n == distinct
        client.close()
    finally:
        broker.close()


def test_the_api_answers_503_while_the_database_is_down_and_recovers(live, tmp_path):
    db = PrivatePostgres()
    try:
        db.start()
        env = live(LANEMAP_DATABASE_URL=db.url)
        env.run("migrate")
        client = start_api(env)
        seen: list[tuple[float, float, int]] = []  # each request's start, end, status
        stop = threading.Event()

        def read():
            with httpx.Client(base_url=str(client.http.base_url), timeout=10) as http:
                while not stop.is_set():
                    began = time.monotonic()
                    r = http.get("/map/lanes", params={"bbox": "5.0,52.0,5.01,52.01"})
                    assert r.json()["message" if r.status_code != 200 else "type"]
                    seen.append((began, time.monotonic(), r.status_code))

        readers = [threading.Thread(target=read) for _ in range(4)]
        for t in readers:
            t.start()
        time.sleep(1.0)
        db.stop()
        down_at = time.monotonic()
        time.sleep(2.0)
        starting_at = time.monotonic()
        db.start()
        up_at = time.monotonic()
        wait_for(lambda: seen and seen[-1][2] == 200 and seen[-1][0] > up_at, 30, "recovery")
        time.sleep(0.5)
        stop.set()
        for t in readers:
            t.join(timeout=15)
        codes = {code for _, _, code in seen}
        assert codes <= {200, 503}, codes  # never a 500, never a dropped connection
        during = [code for t0, t1, code in seen if down_at < t0 and t1 < starting_at]
        assert len(during) > 10 and set(during) == {503}
        assert all(code == 200 for _, _, code in seen[-5:])
        client.close()
    finally:
        db.close()


def test_the_same_segment_processed_twice_at_once_gives_one_result(live, corner):
    # Each detection stored as it came (no tracking, which keeps a subset: test_workers), so
    # that one set of observations has an exact count.
    env = live(LANEMAP_LANE_DETECTOR_FACTORY=FAKE_DETECTOR, LANEMAP_FAKE_DETECT_S="0.3",
               LANEMAP_LANE_TRACKING="0")  # fmt: skip
    env.run("migrate")
    client = start_api(env)
    env.start("calibrator", "worker", "--queues", "calibration")
    seg_id = client.upload(corner / "video.mp4", corner / "gps.csv").json()["id"]
    wait_for(lambda: client.status(seg_id)["status"] != "uploaded", 120, "calibration")
    wait_for(lambda: client.status(seg_id)["status"] in ("calibrated", *FINAL), 120, "calibrated")
    # The calibration worker queued the lane stage once; a second delivery of it, as after
    # a redelivery, goes to a second lane worker while the first is at work.
    from mapping_service.core.queue import make_celery
    from mapping_service.core.settings import Settings

    celery = make_celery(Settings(broker_url=env.env["LANEMAP_BROKER_URL"], _env_file=None))
    celery.send_task("lanes.detect_segment", args=[seg_id])
    env.start("lanes-a", "worker", "--queues", "lanes")
    env.start("lanes-b", "worker", "--queues", "lanes,map")
    final = client.wait(seg_id, timeout_s=300)
    assert final["status"] == "mapped", (env.log("lanes-a"), env.log("lanes-b"))
    wait_for(lambda: "run_lanes ended" in env.log("lanes-a") + env.log("lanes-b"), 60, "both")
    n, distinct, _ = _counts(env, seg_id)
    assert n == distinct == 2 * len(range(0, 60, 5))  # one set of observations, not two
    started = [json.loads(x) for name in ("lanes-a", "lanes-b")
               for x in env.log(name).splitlines() if "run_lanes started" in x]  # fmt: skip
    assert len(started) == 2 and all(x["segment_id"] == seg_id for x in started)
    client.close()


def test_sigterm_lets_a_worker_finish_its_task(live, corner):
    # No tracking: the lane stage's one run stores an exact count of observations.
    env = live(LANEMAP_LANE_DETECTOR_FACTORY=FAKE_DETECTOR, LANEMAP_FAKE_DETECT_S="0.4",
               LANEMAP_LANE_TRACKING="0")  # fmt: skip
    env.run("migrate")
    client = start_api(env)
    worker = env.start("worker", "worker")
    seg_id = client.upload(corner / "video.mp4", corner / "gps.csv").json()["id"]

    def half_way():
        st = client.status(seg_id)
        return st["status"] == "detecting" and 0 < st["progress"]["done"] < st["progress"]["total"]

    wait_for(half_way, 300, "the lane stage to be under way")
    worker.send_signal(signal.SIGTERM)
    assert worker.wait(timeout=120) == 0, env.log("worker")
    st = client.status(seg_id)
    assert st["progress"]["done"] == st["progress"]["total"]  # the stage ran to its end
    n, _, attempts = _counts(env, seg_id)
    assert n == 2 * len(range(0, 60, 5)) and attempts == 1  # the lane stage ran once
    env.start("worker-again", "worker")
    assert client.wait(seg_id, timeout_s=120)["status"] == "mapped"
    client.close()


def test_sigterm_lets_the_api_finish_an_upload_under_way(live, simulated):
    env = live()
    env.run("migrate")
    client = start_api(env)
    api = env.processes[-1]
    folder = simulated.folders[0]
    boundary = "lanemapboundary"
    parts = b""
    for name, path in (("video", folder / "video.mp4"), ("gps", folder / "gps.csv")):
        disposition = f'form-data; name="{name}"; filename="{path.name}"'
        head = f"--{boundary}\r\nContent-Disposition: {disposition}\r\n\r\n".encode()
        parts += head + path.read_bytes() + b"\r\n"
    body = parts + f"--{boundary}--\r\n".encode()
    host, port = client.http.base_url.host, client.http.base_url.port
    key = client.http.headers["authorization"]
    head = (f"POST /segments HTTP/1.1\r\nHost: {host}\r\nAuthorization: {key}\r\n"
            f"Content-Type: multipart/form-data; boundary={boundary}\r\n"
            f"Content-Length: {len(body)}\r\nConnection: close\r\n\r\n").encode()  # fmt: skip
    with socket.create_connection((host, port), timeout=30) as s:
        s.sendall(head + body[: len(body) // 2])
        time.sleep(0.5)
        api.send_signal(signal.SIGTERM)  # while half the upload is still to come
        time.sleep(1.0)
        s.sendall(body[len(body) // 2 :])
        answer = b""
        while chunk := s.recv(65536):
            answer += chunk
    assert answer.startswith(b"HTTP/1.1 202"), answer[:300]
    # uvicorn, its shutdown done, re-raises the signal it caught: the exit is "by SIGTERM".
    assert api.wait(timeout=30) in (0, -signal.SIGTERM)
    assert "Finished server process" in env.log("api")
    client.close()


def test_a_full_disk_during_an_upload_is_a_507_and_keeps_nothing(service, corner, tmp_path):
    """The blob store on a real file system of 256 KiB (a tmpfs), filled by the upload."""
    disk = tmp_path / "small-disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(disk)],
                             capture_output=True)  # fmt: skip
    if mounted.returncode != 0:
        missing("mounting a small file system needs root")
    try:
        service.client.app.state.lanemap.store = LocalBlobStore(disk)
        video = (corner / "video.mp4").read_bytes()
        assert len(video) > 256 * 1024  # larger than the disk
        r = post(service, video, (corner / "gps.csv").read_bytes())
        assert r.status_code == 507, r.text
        assert r.json()["error"] == "insufficient_storage" and r.headers["retry-after"]
        assert [p for p in disk.rglob("*") if p.is_file()] == []  # no partial blob
        assert row_count(service, "segments") == 0
        small = post(service, video[:1000], b"t,lat,lon\n")  # the disk has room again
        assert small.status_code == 422
    finally:
        subprocess.run(["umount", str(disk)], check=True)


def test_a_sigkill_of_the_embedded_service_loses_nothing(live, corner, tmp_path):
    """``lanemap serve`` (embedded: SQLite, the SQLite broker, workers in process) killed
    with SIGKILL while a segment is being detected and another upload is half sent: after a
    restart the half upload's temporary file is gone, and the cut-off segment is taken up at
    once, not after the reconciler's ``stuck_after_s`` (15 minutes)."""
    env = live(
        LANEMAP_DATABASE_URL=f"sqlite:///{tmp_path / 'embedded.sqlite'}",
        LANEMAP_BROKER_URL=f"sqla+sqlite:///{tmp_path / 'embedded-broker.sqlite'}",
        LANEMAP_LANE_DETECTOR_FACTORY=FAKE_DETECTOR, LANEMAP_FAKE_DETECT_S="0.4",
    )  # fmt: skip
    env.run("migrate")
    key = api_key(env)
    port = free_port()
    serve = ("serve", "--host", "127.0.0.1", "--port", str(port))
    first = env.start("embedded", *serve)
    client = LaneMapClient(f"http://127.0.0.1:{port}", key)
    client.wait_ready(timeout_s=60)
    seg_id = client.upload(corner / "video.mp4", corner / "gps.csv").json()["id"]

    def detecting():
        st = client.status(seg_id)
        return st["status"] == "detecting" and st["progress"]["done"] > 0

    wait_for(detecting, 300, "the lane stage to be under way")
    body = b'--b0\r\nContent-Disposition: form-data; name="video"; filename="v.mp4"\r\n\r\n'
    head = (f"POST /segments HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {key}\r\n"
            "Content-Type: multipart/form-data; boundary=b0\r\n"
            "Content-Length: 10000000\r\n\r\n").encode()  # fmt: skip
    tmp_blobs = tmp_path / "data" / "blobs" / "tmp"
    with socket.create_connection(("127.0.0.1", port), timeout=30) as s:
        s.sendall(head + body + (corner / "video.mp4").read_bytes()[:200_000])
        wait_for(lambda: list(tmp_blobs.glob("*.part")), 30, "the half upload's file")
        first.kill()  # SIGKILL: no shutdown of any kind
        first.wait(timeout=30)
    assert list(tmp_blobs.glob("*.part"))  # what the kill left
    eng = make_engine(env.database_url)
    with eng.connect() as c:  # cut off in the middle of its lane stage
        cut = c.execute(text("SELECT status, stage_done, stage_total FROM segments WHERE id = :i"),
                        {"i": seg_id}).one()  # fmt: skip
    eng.dispose()
    assert cut[0] == "detecting" and cut[1] < cut[2], cut
    env.start("embedded-again", *serve)
    client.wait_ready(timeout_s=60)
    assert not list(tmp_blobs.glob("*.part")), env.log("embedded-again")
    assert client.wait(seg_id, timeout_s=300)["status"] == "mapped", env.log("embedded-again")
    client.close()

"""Uploads as an attacker would make them: files that are not a known container, codecs
and sizes past the limits (refused from the headers, before a frame is decoded), names that
try to climb out of the blob store, oversized and malformed multipart headers; and decoding
in the worker confined to a child process, so a file that exhausts memory or time fails its
segment and leaves the worker working."""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np
import pytest

from mapping_service.workers.calibration_stage import run_calibration
from mapping_service.workers.tasks import run_stage
from tests.service.conftest import blob_files, row_count
from tests.service.test_api_upload import post


def _video(path: Path, fmt: str, codec: str, size=(64, 48), frames=24, pix="yuv420p") -> bytes:
    with av.open(str(path), "w", format=fmt) as out:
        stream = out.add_stream(codec, rate=10)
        stream.width, stream.height, stream.pix_fmt = *size, pix
        for i in range(frames):
            img = np.full((size[1], size[0], 3), (i * 10) % 255, np.uint8)
            for packet in stream.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                out.mux(packet)
        for packet in stream.encode():
            out.mux(packet)
    return path.read_bytes()


@pytest.fixture
def gps(simulated) -> bytes:
    return (simulated.folders[0] / "gps.csv").read_bytes()


def _refused(service, video: bytes, gps: bytes, needle: str) -> None:
    r = post(service, video, gps)
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "video" and needle in r.json()["message"], r.json()
    assert blob_files(service.settings) == [] and row_count(service, "segments") == 0


def test_a_file_that_is_no_known_container_never_reaches_the_decoder(service, gps, tmp_path):
    png = b"\x89PNG\r\n\x1a\n" + bytes(2000)
    _refused(service, png, gps, "not a video container")
    gif = _video(tmp_path / "a.gif", "gif", "gif", pix="rgb8")
    _refused(service, gif, gps, "not a video container")


def test_a_codec_outside_the_list_is_refused(service, gps, tmp_path):
    ffv1 = _video(tmp_path / "a.mkv", "matroska", "ffv1")
    _refused(service, ffv1, gps, "codec ffv1 is not accepted")


def test_size_length_and_frame_limits_are_checked_before_decoding(service, gps, tmp_path):
    video = _video(tmp_path / "a.mp4", "mp4", "libx264", size=(320, 240))
    service.settings.max_video_pixels = 320 * 200
    _refused(service, video, gps, "320x240")
    service.settings.max_video_pixels = 320 * 240
    service.settings.max_video_frames = 20
    _refused(service, video, gps, "24 frames")
    service.settings.max_video_frames = 1000
    service.settings.max_video_s = 2.0
    _refused(service, video, gps, "at most 2 s")


def test_names_that_climb_out_of_the_store_are_ignored(service, simulated):
    folder = simulated.folders[0]
    files = {
        "video": ("../../../../tmp/evil.mp4", (folder / "video.mp4").read_bytes(), "video/mp4"),
        "gps": ("/etc/passwd", (folder / "gps.csv").read_bytes(), "text/csv"),
    }
    r = service.client.post("/segments", files=files, headers=service.auth())
    assert r.status_code == 202, r.text
    root = service.settings.blob_dir.resolve()
    assert all(p.resolve().is_relative_to(root) for p in blob_files(service.settings))
    assert not Path("/tmp/evil.mp4").exists()
    for bad in ("..%2F..%2Fetc%2Fpasswd", "%2e%2e", "a" * 5000):
        assert service.client.get(f"/segments/{bad}", headers=service.auth()).status_code == 404


def _multipart(headers: bytes, body: bytes = b"x") -> bytes:
    return b"--b\r\n" + headers + b"\r\n\r\n" + body + b"\r\n--b--\r\n"


@pytest.mark.parametrize(
    "raw",
    [
        _multipart(b'Content-Disposition: form-data; name="video"; filename="' + b"a" * 20000),
        _multipart(b"\r\n".join(b"X-H%d: v" % i for i in range(40))),
        _multipart(b"Content-Disposition form-data name=video"),
        _multipart(b'Content-Disposition: form-data; name="\xff\xfe"'),
        b'--b\r\nContent-Disposition: form-data; name="video"\r\n\r\nunterminated',
    ],
    ids=["long header", "many headers", "no colon", "binary name", "no end"],
)
def test_malformed_multipart_headers_are_refused(service, raw):
    headers = {**service.auth(), "Content-Type": "multipart/form-data; boundary=b"}
    r = service.client.post("/segments", content=raw, headers=headers)
    assert 400 <= r.status_code < 500 and r.json()["message"], r.text
    assert blob_files(service.settings) == [] and row_count(service, "segments") == 0


@pytest.mark.parametrize("bad", ["abc", "-1", "99999999999999999999999"])
def test_malformed_content_length_is_refused(service, bad, gps):
    headers = {**service.auth(), "Content-Type": "multipart/form-data; boundary=b",
               "Content-Length": bad}  # fmt: skip
    r = service.client.post("/segments", content=_multipart(b"X: y"), headers=headers)
    assert 400 <= r.status_code < 500


def test_decoding_past_its_limits_fails_the_segment_not_the_worker(service, simulated):
    ids = []
    for folder in simulated.folders[:2]:
        r = post(service, (folder / "video.mp4").read_bytes(), (folder / "gps.csv").read_bytes())
        ids.append(r.json()["id"])

    service.settings.decode_memory_bytes = 256 * 1024**2  # too little for the decoding child
    assert run_stage(None, run_calibration, ids[0], service.ctx) == "failed"
    st = service.client.get(f"/segments/{ids[0]}", headers=service.auth()).json()
    assert "decod" in st["error"], st
    service.settings.decode_memory_bytes = 8 * 1024**3
    service.settings.decode_timeout_s = 0.5  # the child cannot even start in this time
    assert run_stage(None, run_calibration, ids[1], service.ctx) == "failed"
    st = service.client.get(f"/segments/{ids[1]}", headers=service.auth()).json()
    assert "longer than" in st["error"], st
    service.settings.decode_timeout_s = 600.0  # and the same worker goes on working
    with service.sessions() as s:
        from mapping_service.segments import repository as repo

        repo.set_status(s, ids[1], "uploaded", error=None)
        s.commit()
    assert run_calibration(service.ctx, ids[1]) in ("calibrated", "insufficient_rotation")

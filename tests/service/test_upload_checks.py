"""Upload validation and the blob store: what a user may get wrong, each with the field and
what to fix, and nothing left behind by a rejected or oversized upload."""

import hashlib

import pytest

from mapping_service.api.upload_pacer import UploadPacer
from mapping_service.core.blob_store import BlobTooLargeError, LocalBlobStore
from mapping_service.segments.upload_checks import UploadRejectedError, check_track, probe_video


def chunks(data: bytes, n: int = 1000):
    for i in range(0, len(data), n):
        yield data[i : i + n]


def test_the_store_hashes_counts_and_keeps_one_copy_of_the_same_bytes(tmp_path):
    store = LocalBlobStore(tmp_path)
    data = bytes(range(256)) * 40
    a = store.put(chunks(data))
    b = store.put(chunks(data, 77))
    assert a == b and a.size == len(data) and a.sha256 == hashlib.sha256(data).hexdigest()
    assert store.local_path(a.key).read_bytes() == data
    store.delete(a.key)
    assert not store.exists(a.key)


def test_an_oversized_upload_stops_and_leaves_nothing(tmp_path):
    store = LocalBlobStore(tmp_path)
    with pytest.raises(BlobTooLargeError, match="limit of 5000 bytes"):
        store.put(chunks(b"x" * 6000), max_bytes=5000)
    assert [p for p in tmp_path.rglob("*") if p.is_file()] == []


def test_keys_that_are_not_blob_keys_are_refused(tmp_path):
    with pytest.raises(KeyError):
        LocalBlobStore(tmp_path).local_path("sha256/../../etc/passwd")


def test_a_simulated_segment_passes(simulated):
    folder = simulated.folders[0]
    video = probe_video(folder / "video.mp4")
    assert (video.frames, video.fps, video.width, video.height) == (24, 10.0, 480, 320)
    assert len(check_track(folder / "gps.csv", video).t) >= 2


def test_a_real_dashcam_video_probes(shared_data):
    video = probe_video(shared_data / "real-video" / "solidWhiteRight.mp4")
    assert video.frames > 100 and video.width > video.height


@pytest.mark.parametrize("kind", ["empty", "text", "truncated"])
def test_broken_videos_are_rejected_naming_the_video(simulated, tmp_path, kind):
    data = (simulated.folders[0] / "video.mp4").read_bytes()
    body = {"empty": b"", "text": b"t,lat,lon\n0,52,5\n" * 50, "truncated": data[:200]}[kind]
    path = tmp_path / "video.mp4"
    path.write_bytes(body)
    with pytest.raises(UploadRejectedError) as err:
        probe_video(path)
    assert err.value.field == "video"


@pytest.mark.parametrize(
    ("rows", "message"),
    [
        ("0,52,5\n1,nan,5\n", "NaN"),
        ("0,52,5\n1,95,5\n", "latitude"),
        ("0,52,5\n2,52.0001,5\n1,52.0002,5\n", "increasing"),
        ("100,52,5\n101,52.0001,5\n", "covers 0.0 s of the 2.4 s video"),
    ],
)
def test_bad_gps_is_rejected_naming_the_gps(simulated, tmp_path, rows, message):
    video = probe_video(simulated.folders[0] / "video.mp4")
    path = tmp_path / "gps.csv"
    path.write_text("t,lat,lon\n" + rows)
    with pytest.raises(UploadRejectedError, match=message) as err:
        check_track(path, video)
    assert err.value.field == "gps"


def test_a_video_with_its_index_first_is_refused_when_cut_short(simulated, tmp_path):
    """An MP4 written with its index at the start (faststart) still opens when its data is cut
    off; the check reads its last seconds and finds them missing."""
    import av

    fast = tmp_path / "fast.mp4"
    with (
        av.open(str(simulated.folders[0] / "video.mp4")) as src,
        av.open(str(fast), "w", format="mp4", options={"movflags": "faststart"}) as out,
    ):
        stream = src.streams.video[0]
        copy = out.add_stream_from_template(stream)
        for packet in src.demux(stream):
            if packet.dts is not None:
                packet.stream = copy
                out.mux(packet)
    assert probe_video(fast).frames == 24
    data = fast.read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: int(len(data) * 0.9)])
    with pytest.raises(UploadRejectedError, match="cut short") as err:
        probe_video(cut)
    assert err.value.field == "video"


def test_the_upload_pacer_holds_uploads_to_its_rate():
    pacer = UploadPacer(1_000_000)  # 1 MB/s
    waits = [pacer.delay(10_000, now=0.0) for _ in range(200)]  # 2 MB at once
    assert waits[:5] == [0.0] * 5  # the first 50 ms worth: a burst let through
    assert waits[-1] == pytest.approx(2.0 - 0.05)  # the last chunk waits for the others
    assert pacer.delay(10_000, now=10.0) == 0.0  # idle long enough: no debt carried
    assert UploadPacer(0).delay(10**9, now=0.0) == 0.0  # no cap

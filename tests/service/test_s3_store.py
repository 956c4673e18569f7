"""The S3 blob store against a real S3 API server: ``LANEMAP_TEST_S3_URL`` when it is set
(MinIO, say), else moto's standalone server started here on a free port of 127.0.0.1."""

from __future__ import annotations

import hashlib
import importlib.util
import os
import random
import shutil
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
import uuid

import pytest
from botocore.exceptions import ClientError

from mapping_service.core.blob_store import BlobTooLargeError, StorageFullError
from mapping_service.core.s3_store import PART_BYTES, S3BlobStore, _storage_error
from mapping_service.core.settings import Settings
from tests.backends import missing
from tests.service.conftest import FAKE_DETECTOR
from tests.service.test_api_upload import post

ACCESS_KEY = os.environ.get("LANEMAP_TEST_S3_ACCESS_KEY_ID", "testing")
SECRET_KEY = os.environ.get("LANEMAP_TEST_S3_SECRET_ACCESS_KEY", "testing")
MIB = 1024**2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def s3_url():
    url = os.environ.get("LANEMAP_TEST_S3_URL")
    if url:
        yield url
        return
    if importlib.util.find_spec("moto") is None:
        why = "moto is not installed and LANEMAP_TEST_S3_URL is not set"
        missing(why)
    port = _free_port()
    url = f"http://127.0.0.1:{port}"
    proc = subprocess.Popen(
        [sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                urllib.request.urlopen(f"{url}/moto-api/", timeout=2).close()
                break
            except urllib.error.HTTPError:  # it answers
                break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    pytest.fail(f"moto's server did not start on {url}")
                time.sleep(0.2)
        yield url
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def _bucket() -> str:
    return f"lanemap-test-{uuid.uuid4().hex[:12]}"


@pytest.fixture
def store(s3_url, tmp_path) -> S3BlobStore:
    s = S3BlobStore(_bucket(), s3_url, "us-east-1", ACCESS_KEY, SECRET_KEY, tmp_path / "cache")
    s.ensure_bucket()
    return s


def objects(store: S3BlobStore) -> list[str]:
    found = store.client.list_objects_v2(Bucket=store.bucket).get("Contents", [])
    return sorted(o["Key"] for o in found)


def open_uploads(store: S3BlobStore) -> list[str]:
    found = store.client.list_multipart_uploads(Bucket=store.bucket).get("Uploads", [])
    return [u["Key"] for u in found]


def chunks(data: bytes, size: int = 64 * 1024):
    return (data[i : i + size] for i in range(0, len(data), size))


@pytest.fixture(scope="module")
def big() -> bytes:
    data = random.Random(5).randbytes(12 * MIB)  # two parts: 8 MiB and 4
    assert len(data) > PART_BYTES
    return data


def test_a_multipart_blob_round_trips_under_its_hash(store, big):
    blob = store.put(chunks(big))
    digest = hashlib.sha256(big).hexdigest()
    assert (blob.key, blob.sha256, blob.size) == (f"sha256/{digest}", digest, len(big))
    body = store.client.get_object(Bucket=store.bucket, Key=blob.key)["Body"].read()
    assert body == big
    assert objects(store) == [blob.key] and open_uploads(store) == []  # tmp/ deleted


def test_the_same_bytes_twice_are_one_object(store, big):
    small = b"t,lat,lon\n0,48.1,11.5\n"
    assert store.put(chunks(big)).key == store.put(chunks(big)).key
    assert store.put([small]).key == store.put([small]).key
    assert len(objects(store)) == 2 and open_uploads(store) == []


@pytest.mark.parametrize("limit", [10 * MIB, 100])
def test_past_the_limit_nothing_is_left(store, big, limit):
    with pytest.raises(BlobTooLargeError):
        store.put(chunks(big), max_bytes=limit)
    assert objects(store) == [] and open_uploads(store) == []


def test_abort_leaves_nothing(store, big):
    w = store.writer()
    for c in chunks(big):
        w.write(c)
    w.abort()
    assert objects(store) == [] and open_uploads(store) == []


@pytest.mark.parametrize("size", [12 * MIB, 1000])
def test_hold_is_called_before_the_blob_is_visible(store, big, size):
    held = []

    def hold(key: str) -> None:
        assert not store.exists(key)
        held.append(key)

    w = store.writer()
    for c in chunks(big[:size]):
        w.write(c)
    blob = w.commit(hold)
    assert held == [blob.key] and store.exists(blob.key)


def test_local_path_downloads_the_exact_bytes_once(store, big):
    blob = store.put(chunks(big))
    path = store.local_path(blob.key)
    assert path.read_bytes() == big
    assert store.local_path(blob.key) == path
    assert list((store.cache.root / "tmp").iterdir()) == []  # downloaded through tmp
    with pytest.raises(FileNotFoundError):
        store.local_path("sha256/" + "0" * 64)


@pytest.mark.parametrize(
    "key", ["../x", "sha256/../../etc/passwd", "sha256/" + "A" * 64, "md5/" + "0" * 64, "tmp/x"]
)
def test_only_blob_keys_are_accepted(store, key):
    for call in (store.local_path, store.exists, store.delete):
        with pytest.raises(KeyError):
            call(key)


def test_delete_removes_the_object_and_its_cached_file(store):
    blob = store.put([b"some bytes"])
    path = store.local_path(blob.key)
    store.delete(blob.key)
    assert not store.exists(blob.key) and not path.exists() and objects(store) == []
    store.delete(blob.key)  # deleting what is gone is no error


def test_a_full_store_is_storage_full():
    for code in ("EntityTooLarge", "QuotaExceeded", "XMinioStorageFull"):
        err = ClientError({"Error": {"Code": code, "Message": "full"}}, "UploadPart")
        assert isinstance(_storage_error(err), StorageFullError)
    other = ClientError({"Error": {"Code": "AccessDenied", "Message": "no"}}, "UploadPart")
    assert _storage_error(other) is other


@pytest.fixture
def settings(tmp_path, database_url, broker_url, s3_url) -> Settings:
    """The ``service`` fixture's app, built by ``create_app`` on the S3 store."""
    return Settings(
        data_dir=tmp_path / "data",
        database_url=database_url,
        broker_url=broker_url,
        lane_detector_factory=FAKE_DETECTOR,
        blob_store="s3",
        s3_endpoint_url=s3_url,
        s3_bucket=_bucket(),  # made by the app
        s3_access_key_id=ACCESS_KEY,
        s3_secret_access_key=SECRET_KEY,
        _env_file=None,
    )


def test_an_upload_through_the_api_lands_in_the_bucket(service, simulated):
    folder = simulated.folders[0]
    video, gps = (folder / "video.mp4").read_bytes(), (folder / "gps.csv").read_bytes()
    r = post(service, video, gps, device_id="cam-1")
    assert r.status_code == 202, r.text
    store = service.client.app.state.lanemap.store
    assert isinstance(store, S3BlobStore) and store.bucket == service.settings.s3_bucket
    keys = {f"sha256/{hashlib.sha256(b).hexdigest()}" for b in (video, gps)}
    assert set(objects(store)) == keys and open_uploads(store) == []
    head = store.client.head_object(
        Bucket=store.bucket, Key=f"sha256/{hashlib.sha256(video).hexdigest()}"
    )
    assert head["ContentLength"] == len(video)
    shutil.rmtree(store.cache.root / "sha256")  # served from the bucket, not the upload's copy
    got = service.client.get(f"/segments/{r.json()['id']}/video", headers=service.auth())
    assert got.status_code == 200 and got.content == video

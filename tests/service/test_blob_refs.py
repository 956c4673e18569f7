"""Who refers to a blob (``segments.blob_refs``): holds, their release and discard, the sweep
of holds left by uploads or deletions that died, and the embedded broker cleared at start."""

from __future__ import annotations

from datetime import timedelta

from sqlalchemy import create_engine, text

from mapping_service.core.queue import clear_embedded_queues, make_celery
from mapping_service.core.tables import BlobHold, utcnow
from mapping_service.segments import blob_refs


def test_a_blob_goes_only_when_nothing_holds_it(service):
    store, sessions = service.ctx.store, service.sessions
    blob = store.put([b"shared bytes"], hold=lambda k: blob_refs.hold(sessions, "a", k))
    blob_refs.hold(sessions, "b", blob.key)
    assert blob_refs.discard_all(sessions, store, [blob.key], "a") == 0  # b still holds it
    assert store.exists(blob.key)
    assert blob_refs.discard_all(sessions, store, [blob.key], "b") == 1
    assert not store.exists(blob.key) and blob_refs.held_by(sessions, "b") == []


def test_the_sweep_frees_only_old_holds(service):
    store, sessions = service.ctx.store, service.sessions
    old = store.put([b"left by a dead upload"], hold=lambda k: blob_refs.hold(sessions, "dead", k))
    new = store.put([b"being uploaded now"], hold=lambda k: blob_refs.hold(sessions, "live", k))
    with sessions() as s:
        s.query(BlobHold).filter(BlobHold.holder == "dead").update(
            {BlobHold.created_at: utcnow() - timedelta(days=2)}
        )
        s.commit()
    assert blob_refs.sweep_stale_holds(sessions, store) == 1
    assert not store.exists(old.key) and store.exists(new.key)
    assert blob_refs.held_by(sessions, "live") == [new.key]
    assert blob_refs.sweep_stale_holds(sessions, store, timedelta(0)) == 1  # alone: all go
    assert not store.exists(new.key)


def test_deleting_a_contributors_data_holds_their_blobs_until_they_are_gone(service, simulated):
    from mapping_service.contributors.data import delete_data, forget_contributor
    from tests.service.test_api_upload import post

    folder = simulated.folders[0]
    r = post(service, (folder / "video.mp4").read_bytes(), (folder / "gps.csv").read_bytes())
    assert r.status_code == 202
    with service.sessions() as s:
        owner = s.execute(text("SELECT contributor_id FROM segments")).scalar_one()
        done = forget_contributor(s, owner)  # committed, but its blobs not yet removed
        s.commit()
    assert sorted(blob_refs.held_by(service.sessions, f"forget:{owner}")) == sorted(done.blobs)
    assert all(service.ctx.store.exists(k) for k in done.blobs)  # until finish, or a sweep
    delete_data(service.sessions, service.ctx.store, service.ctx.dispatcher, owner)
    blob_refs.discard_all(service.sessions, service.ctx.store, done.blobs, f"forget:{owner}")
    assert not any(service.ctx.store.exists(k) for k in done.blobs)
    assert blob_refs.held_by(service.sessions, f"forget:{owner}") == []


def test_the_embedded_broker_drops_stage_messages_and_delivered_ones_at_start(tmp_path, settings):
    url = f"sqla+sqlite:///{tmp_path / 'broker.sqlite'}"
    celery = make_celery(settings.model_copy(update={"broker_url": url}))
    for task, queue in (("calibration.fit_segment", "calibration"),
                        ("lanes.detect_segment", "lanes"), ("map.refuse_area", "map"),
                        ("map.fuse_area", "map")):  # fmt: skip
        celery.send_task(task, args=["s1"], queue=queue)
    engine = create_engine(url.removeprefix("sqla+"))
    with engine.begin() as c:  # one map message delivered to a worker that was then killed
        c.execute(text("UPDATE kombu_message SET visible = :no WHERE id = "
                       "(SELECT max(id) FROM kombu_message)"), {"no": False})  # fmt: skip
    assert clear_embedded_queues(url) == 3  # calibration, lanes, the delivered map message
    with engine.connect() as c:
        left = c.execute(text("SELECT count(*) FROM kombu_message WHERE visible")).scalar_one()
    engine.dispose()
    assert left == 1  # the map message still waiting is kept
    assert clear_embedded_queues("redis://127.0.0.1:6379/15") == 0  # Redis redelivers itself

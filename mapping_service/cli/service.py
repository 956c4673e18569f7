"""The service's subcommands: ``serve``, ``worker``, ``migrate``, ``keys create|revoke``, ``demo``,
``export``, ``contributors forget`` and ``devices set-camera|show``.
``--data-dir`` (or ``LANEMAP_DATA_DIR``) says where the embedded default keeps its files."""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

#: Loggers whose start-up lines (Alembic's migration steps, Celery's banner and warnings)
#: are shown only with ``--verbose``.
CHATTY = ("alembic", "celery", "kombu")


def _configure(args: argparse.Namespace):
    if getattr(args, "data_dir", None):
        os.environ["LANEMAP_DATA_DIR"] = str(args.data_dir)
    from mapping_service.core.logs import configure_logging
    from mapping_service.core.settings import get_settings

    get_settings.cache_clear()
    settings = get_settings()
    args.new_data_dir = not settings.data_dir.exists()
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    configure_logging(settings.log_format)
    if not getattr(args, "verbose", False):
        for name in CHATTY:
            logging.getLogger(name).setLevel(logging.WARNING)
    return settings


def database_shown(settings) -> str:
    """Where the service's database is, for the user (no password)."""
    from sqlalchemy.engine import make_url

    url = make_url(settings.resolved_database_url)
    if url.drivername.startswith("sqlite"):
        return f"{url.database} (data dir {settings.data_dir.resolve()})"
    return url.render_as_string(hide_password=True)


#: How long an idle client connection stays open: a map viewer asks again every few seconds
#: (uvicorn's own 5 s would make it connect anew each time); nginx's default.
KEEP_ALIVE_S = 75


def _period(settings) -> float:
    return max(1.0, min(300.0, settings.stuck_after_s / 2))


def _serve(args: argparse.Namespace) -> int:
    settings = _configure(args)
    from mapping_service.api.app import create_app
    from mapping_service.core.migrations import upgrade

    if not args.no_workers and not _alone_on(settings.data_dir):
        print(f"lanemap: another 'lanemap serve' uses {settings.data_dir.resolve()}; stop it "
              "or give this one another --data-dir", file=sys.stderr)  # fmt: skip
        return 2
    upgrade(settings.resolved_database_url)
    # Alone on its data, the embedded service removes every upload's leftovers at start; API
    # processes that share it with others only those untouched for an hour.
    _sweep(settings, older_than_s=3600.0 if args.no_workers else 0.0)
    if args.no_workers:
        import uvicorn

        from mapping_service.core.logs import logging_config

        # Several processes share the port; each builds its app from the same environment.
        uvicorn.run(
            "mapping_service.api.app:create_app", factory=True, host=args.host, port=args.port,
            workers=args.processes, log_config=logging_config(settings.log_format),
            timeout_keep_alive=KEEP_ALIVE_S,
        )  # fmt: skip
        return 0
    app = create_app(settings)
    from mapping_service.core.queue import QUEUES
    from mapping_service.workers.runner import serve_embedded

    print(
        f"LaneMap on http://{args.host}:{args.port}/ (the web page; the API's docs at /docs; "
        f"data in {settings.data_dir.resolve()})",
        flush=True,
    )
    serve_embedded(app, args.host, args.port, list(QUEUES), _period(settings), args.verbose)
    return 0


#: The embedded service's lock on its data dir, held as long as the process lives.
_DATA_LOCK = []


def _alone_on(data_dir: Path) -> bool:
    """Takes the data dir's lock (a second embedded service would sweep the first one's
    uploads away and enqueue its work twice); False if another process holds it."""
    import fcntl

    lock = (Path(data_dir) / "serve.lock").open("a")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        lock.close()
        return False
    _DATA_LOCK.append(lock)
    return True


def _sweep(settings, older_than_s: float) -> None:
    """What uploads that died mid-way left: temporary files, and holds on blobs (all of them
    when the service is alone on its data, else those a day old)."""
    from datetime import timedelta

    from mapping_service.core.blob_store import blob_store_for
    from mapping_service.core.database import engine_for, session_factory
    from mapping_service.segments.blob_refs import STALE_HOLD, sweep_stale_holds

    store = blob_store_for(settings)
    parts = store.sweep_partial(older_than_s) if hasattr(store, "sweep_partial") else 0
    sessions = session_factory(engine_for(settings.resolved_database_url))
    age = timedelta(0) if older_than_s == 0 else STALE_HOLD
    blobs = sweep_stale_holds(sessions, store, age)
    if parts or blobs:
        print(f"lanemap: removed {parts} unfinished upload file(s) and {blobs} blob(s) "
              "that no upload holds any more", file=sys.stderr)  # fmt: skip


def _worker(args: argparse.Namespace) -> int:
    settings = _configure(args)
    from mapping_service.workers.runner import run_worker

    queues = [q for q in args.queues.split(",") if q]
    run_worker(queues, _period(settings), metrics_port=args.metrics_port, verbose=args.verbose)
    return 0


def _migrate(args: argparse.Namespace) -> int:
    settings = _configure(args)
    from mapping_service.core.migrations import upgrade

    upgrade(settings.resolved_database_url)
    print("the database is at the newest revision")
    return 0


def _keys_create(args: argparse.Namespace) -> int:
    settings = _configure(args)
    from mapping_service.contributors.keys import KeyNameError, ScopeError, create_key
    from mapping_service.core.database import engine_for, session_factory, unit_of_work
    from mapping_service.core.migrations import upgrade

    if args.new_data_dir and settings.database_url is None:
        print(f"lanemap: there was no LaneMap data in {settings.data_dir.resolve()}: a new "
              "database is made there; 'lanemap serve' must be given the same --data-dir "
              "(or run from the same folder) to accept this key", file=sys.stderr)  # fmt: skip
    upgrade(settings.resolved_database_url)
    try:
        with unit_of_work(session_factory(engine_for(settings.resolved_database_url))) as s:
            new = create_key(s, args.name, args.scopes)
    except (KeyNameError, ScopeError) as err:
        print(f"lanemap: {err}", file=sys.stderr)
        return 2
    print(f"lanemap: the key is kept in {database_shown(settings)}", file=sys.stderr)
    print(f"API key for contributor {new.contributor_id} ({new.name}, {args.scopes}); shown once:")
    print(new.key)
    return 0


def _keys_revoke(args: argparse.Namespace) -> int:
    settings = _configure(args)
    from mapping_service.contributors.keys import revoke_key
    from mapping_service.core.database import engine_for, session_factory, unit_of_work

    with unit_of_work(session_factory(engine_for(settings.resolved_database_url))) as s:
        found = revoke_key(s, args.contributor_id)
    if not found:
        print(f"lanemap: no contributor {args.contributor_id}", file=sys.stderr)
        return 2
    print(f"the key of contributor {args.contributor_id} is revoked")
    return 0


def _devices_set_camera(args: argparse.Namespace) -> int:
    """An operator gives a contributor's device its known camera (as
    ``PUT /devices/{device_id}/camera`` does)."""
    import json

    settings = _configure(args)
    from geometry.camera_file import CameraFileError
    from mapping_service.core.database import engine_for, session_factory, unit_of_work
    from mapping_service.core.migrations import upgrade
    from mapping_service.segments.device_cameras import DeviceCameraError, set_camera

    try:
        data = json.loads(Path(args.camera).read_text())
    except FileNotFoundError:
        print(f"lanemap: {args.camera}: no such file", file=sys.stderr)
        return 2
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        print(f"lanemap: {args.camera}: not JSON ({err})", file=sys.stderr)
        return 2
    upgrade(settings.resolved_database_url)
    try:
        with unit_of_work(session_factory(engine_for(settings.resolved_database_url))) as s:
            row = set_camera(s, args.contributor_id, args.device_id, data, str(args.camera))
            camera = dict(row.camera)
    except (CameraFileError, DeviceCameraError) as err:
        print(f"lanemap: {err} (the format: README.md, 'The camera file')", file=sys.stderr)
        return 2
    print(json.dumps(camera))
    return 0


def _devices_show(args: argparse.Namespace) -> int:
    import json

    settings = _configure(args)
    from mapping_service.core.database import engine_for, session_factory
    from mapping_service.core.migrations import upgrade
    from mapping_service.segments.device_cameras import get_camera

    upgrade(settings.resolved_database_url)
    with session_factory(engine_for(settings.resolved_database_url))() as s:
        row = get_camera(s, args.contributor_id, args.device_id)
        camera = None if row is None else dict(row.camera)
    if camera is None:
        print(f"lanemap: contributor {args.contributor_id}'s device {args.device_id!r} has no "
              "known camera", file=sys.stderr)  # fmt: skip
        return 1
    print(json.dumps(camera))
    return 0


def _export(args: argparse.Namespace) -> int:
    from mapping_service.cli.export import run_export

    return run_export(args, _configure(args))


def _forget(args: argparse.Namespace) -> int:
    """An operator deletes a contributor's data (as ``DELETE /contributors/me/data`` does)."""
    settings = _configure(args)
    from mapping_service.contributors.data import delete_data
    from mapping_service.core.blob_store import blob_store_for
    from mapping_service.core.database import engine_for, session_factory
    from mapping_service.core.queue import CeleryDispatcher, make_celery
    from mapping_service.core.tables import Contributor

    sessions = session_factory(engine_for(settings.resolved_database_url))
    with sessions() as s:
        if s.get(Contributor, args.contributor_id) is None:
            print(f"lanemap: no contributor {args.contributor_id}", file=sys.stderr)
            return 2
    dispatcher = CeleryDispatcher(make_celery(settings))
    done = delete_data(sessions, blob_store_for(settings), dispatcher, args.contributor_id)
    print(
        f"deleted {done.segments} segments, {done.observations} observations and "
        f"{done.map_lanes} map lanes; {len(done.refuse_from)} map cells queued to be fused again"
    )
    return 0


def _demo(args: argparse.Namespace) -> int:
    from mapping_service.cli.demo import run_demo

    return run_demo(args)


def add_service_commands(sub) -> None:
    data_dir = {"help": "where the embedded default keeps its files (./lanemap-data)"}
    verbose = {"action": "store_true", "help": "also Alembic's and Celery's start-up lines"}
    serve = sub.add_parser("serve", help="run the API (and, embedded, the workers)")
    serve.add_argument("--host", default="127.0.0.1", help="address to listen on (127.0.0.1)")
    serve.add_argument("--port", type=int, default=8000, help="port to listen on (8000)")
    serve.add_argument("--data-dir", **data_dir)
    serve.add_argument("--verbose", **verbose)
    serve.add_argument("--no-workers", action="store_true", help="the API alone")
    serve.add_argument("--processes", type=int, default=1, help="API processes (with --no-workers)")
    serve.set_defaults(func=_serve)

    worker = sub.add_parser("worker", help="run a worker for some queues")
    worker.add_argument(
        "--queues", default="calibration,lanes,map", help="comma-separated (all three)"
    )
    worker.add_argument("--metrics-port", type=int, default=None, help="serve task metrics")
    worker.add_argument("--data-dir", **data_dir)
    worker.add_argument("--verbose", **verbose)
    worker.set_defaults(func=_worker)

    migrate = sub.add_parser("migrate", help="bring the database to the newest schema")
    migrate.add_argument("--data-dir", **data_dir)
    migrate.add_argument("--verbose", **verbose)
    migrate.set_defaults(func=_migrate)

    keys = sub.add_parser("keys", help="contributors' API keys")
    keys_sub = keys.add_subparsers(dest="keys_command", required=True)
    create = keys_sub.add_parser("create", help="make a key; it is printed once, on the last line")
    create.add_argument("name", help="who the key is for (printable, 1-200 characters)")
    create.add_argument("--scopes", default="upload,read", help="of upload, read, admin")
    create.add_argument("--data-dir", **data_dir)
    create.add_argument("--verbose", **verbose)
    create.set_defaults(func=_keys_create)
    revoke = keys_sub.add_parser("revoke", help="refuse a contributor's key from now on")
    revoke.add_argument("contributor_id", type=int, help="as keys create printed it")
    revoke.add_argument("--data-dir", **data_dir)
    revoke.add_argument("--verbose", **verbose)
    revoke.set_defaults(func=_keys_revoke)

    devices = sub.add_parser("devices", help="contributors' devices: their known cameras")
    devices_sub = devices.add_subparsers(dest="devices_command", required=True)
    camera_help = "a camera file (README.md, 'The camera file'): calibrate --json's output or a "
    set_camera = devices_sub.add_parser(
        "set-camera", help="give a device its known camera; its segments then use it"
    )
    set_camera.add_argument("device_id", metavar="DEVICE", help="the uploads' device_id")
    set_camera.add_argument("--camera", required=True, help=camera_help + "calibration.json")
    set_camera.add_argument("--contributor-id", type=int, required=True, help="whose device it is")
    set_camera.add_argument("--data-dir", **data_dir)
    set_camera.add_argument("--verbose", **verbose)
    set_camera.set_defaults(func=_devices_set_camera)
    show = devices_sub.add_parser("show", help="print a device's known camera as JSON")
    show.add_argument("device_id", metavar="DEVICE", help="the device_id its uploads give")
    show.add_argument("--contributor-id", type=int, required=True, help="whose device it is")
    show.add_argument("--data-dir", **data_dir)
    show.add_argument("--verbose", **verbose)
    show.set_defaults(func=_devices_show)

    ex = sub.add_parser("export", help="write the map inside a box as GeoJSON or Lanelet2")
    ex.add_argument("--bbox", required=True, help="min_lon,min_lat,max_lon,max_lat")
    ex.add_argument(
        "--format", choices=("geojson", "lanelet2"), default="geojson", help="(geojson)"
    )
    ex.add_argument("--out", type=Path, default=None, help="a file (default: standard output)")
    ex.add_argument(
        "--candidates", action="store_true", help="also lanes not yet seen often enough to publish"
    )
    ex.add_argument("--data-dir", **data_dir)
    ex.add_argument("--verbose", **verbose)
    ex.set_defaults(func=_export)

    people = sub.add_parser("contributors", help="contributors' data")
    people_sub = people.add_subparsers(dest="contributors_command", required=True)
    forget = people_sub.add_parser(
        "forget", help="delete everything a contributor uploaded, and fuse their map cells again"
    )
    forget.add_argument("contributor_id", type=int, help="as keys create printed it")
    forget.add_argument("--data-dir", **data_dir)
    forget.add_argument("--verbose", **verbose)
    forget.set_defaults(func=_forget)

    demo = sub.add_parser("demo", help="simulate a segment, upload it, show what was found")
    demo.add_argument("--url", default=None, help="a running service (default: start one)")
    demo.add_argument("--key", default=None, help="an API key (default: make one)")
    demo.add_argument("--data-dir", **data_dir)
    demo.add_argument("--verbose", **verbose)
    demo.add_argument(
        "--frames", type=int, default=60, help="frames of the simulated drive (60, at 10 fps)"
    )
    demo.add_argument("--port", type=int, default=8765, help="for the embedded service")
    demo.set_defaults(func=_demo)

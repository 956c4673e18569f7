"""The ``lanemap`` command."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected WIDTHxHEIGHT such as 480x320, got {text!r}"
        ) from None
    if w < 32 or h < 32 or w % 2 or h % 2:
        raise argparse.ArgumentTypeError("width and height must be even and at least 32 pixels")
    return w, h


def _positive(kind):
    def parse(text: str):
        value = kind(text)
        if value <= 0:
            raise argparse.ArgumentTypeError(f"must be positive, got {text}")
        return value

    return parse


def _simulate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from sim.recorder import SimulationRequest, simulate

    width, height = args.size
    req = SimulationRequest(
        out=Path(args.out),
        preset=args.preset,
        seed=args.seed,
        segments=args.segments,
        vehicles=args.vehicles,
        frames=args.frames,
        fps=args.fps,
        width=width,
        height=height,
        workers=args.workers,
        supersample=args.supersample,
        depth=args.depth,
        distortion=args.distortion,
        varied=args.varied,
    )
    with tqdm(
        total=req.segments * req.frames, unit="frame", desc="simulate", disable=args.quiet
    ) as bar:
        try:
            folders = simulate(req, progress=bar.update)
        except ValueError as err:
            print(f"lanemap simulate: {err}", file=sys.stderr)
            return 2
    for folder in folders:
        print(folder)
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    import json

    from geometry.gps_files import GpsFormatError, read_track
    from mapping_service.workers.camera_calibration import calibrate_frames
    from model.inference import NetworkCameraEstimator, read_frames

    try:
        frames, fps = read_frames(Path(args.video))
        track = read_track(Path(args.gps)) if args.gps else None
        estimator = NetworkCameraEstimator(args.checkpoint)
    except (FileNotFoundError, ValueError, GpsFormatError) as err:
        print(f"lanemap calibrate: {err}", file=sys.stderr)
        return 2
    from tqdm import tqdm

    with tqdm(total=len(frames), unit="frame", desc="calibrate", disable=args.json) as bar:

        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        cal, diag = calibrate_frames(frames, fps, estimator, args.rz_min, track, progress)
    if args.plot:
        from mapping_service.cli.calibration_plot import draw_calibration

        draw_calibration(cal, diag, Path(args.plot))
    out = cal.to_json()
    out["gps_scale"] = diag.gps_scale
    if args.json:
        print(json.dumps(out))
    else:
        focal = "none (the segment never turns enough)"
        if cal.fx is not None:
            lo, hi = cal.focal_interval
            focal = f"{cal.fx:.1f} px  (90 % interval {lo:.1f}-{hi:.1f})"
        print(f"verdict          {cal.verdict}")
        for reason in cal.reasons:
            print(f"  because        {reason}")
        print(
            f"focal length     {focal}  (pairs used {cal.frames_used}/{cal.frames_total}, "
            f"largest |r_z| {cal.max_abs_rz:.3f} rad)"
        )
        print(f"principal point  {cal.cx:.1f}, {cal.cy:.1f} px  ({cal.width}x{cal.height})")
        for label, value, (lo, hi), unit in (
            ("camera height", cal.camera_height_m.value, cal.height_interval_m, "m"),
            ("pitch", cal.pitch_deg.value, cal.pitch_interval_deg, "deg"),
            ("roll", cal.roll_deg.value, cal.roll_interval_deg, "deg"),
        ):
            known = f"{lo:.2f}-{hi:.2f}" if math.isfinite(lo) else "unknown"
            print(f"{label:<16} {value:.2f} {unit}  (90 % interval {known})")
        print(f"yaw offset       {cal.yaw_deg.value:.2f} deg")
    return 0


def _eval(args: argparse.Namespace) -> int:
    import dataclasses
    import json

    from model.openlane_files import OpenLaneFileError, evaluate

    try:
        scores = evaluate(Path(args.pred), Path(args.gt), Path(args.list))
    except OpenLaneFileError as err:
        print(f"lanemap eval: {err}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(dataclasses.asdict(scores)))
        return 0
    print(f"OpenLane 3D lanes, {scores.frames} images")
    print(f"F1 {100 * scores.f1:.2f}  recall {100 * scores.recall:.2f}  ", end="")
    print(f"precision {100 * scores.precision:.2f}  category {100 * scores.category_accuracy:.2f}")
    print(f"x error near / far  {scores.x_error_near:.3f} / {scores.x_error_far:.3f} m")
    print(f"z error near / far  {scores.z_error_near:.3f} / {scores.z_error_far:.3f} m")
    return 0


def _detect(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from geometry.camera_file import CameraFileError, read_camera
    from mapping_service.cli.detect import detect_file
    from model.inference import NetworkLaneDetector

    bar = tqdm(unit="frame", desc="detect", disable=args.quiet)

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)

    try:
        camera = read_camera(Path(args.camera))
        detector = NetworkLaneDetector(args.checkpoint, args.depth_checkpoint)
        n = detect_file(Path(args.source), camera, detector, Path(args.out), progress)
    except (FileNotFoundError, ValueError, CameraFileError) as err:
        print(f"lanemap detect: {err}", file=sys.stderr)
        return 2
    finally:
        bar.close()
    print(f"{args.out}: lanes of {n} frame(s), OpenLane JSON and an overlay")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from mapping_service.cli.corpus import add_corpus_command
    from mapping_service.cli.service import add_service_commands
    from mapping_service.cli.train import add_train_command
    from sim.presets import PRESETS

    parser = argparse.ArgumentParser(prog="lanemap", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser(
        "simulate", help="record segments (video + GPS + ground truth) in a synthetic world"
    )
    sim.add_argument("--out", required=True, help="output folder")
    sim.add_argument(
        "--preset", default="rural", choices=sorted(PRESETS), help="the kind of road (rural)"
    )
    sim.add_argument("--seed", type=int, default=0, help="the world's random seed (0)")
    sim.add_argument("--segments", type=_positive(int), default=1, help="drives per vehicle (1)")
    sim.add_argument(
        "--vehicles", type=_positive(int), default=1, help="vehicles, each its own dashcam (1)"
    )
    sim.add_argument("--frames", type=_positive(int), default=100, help="frames per segment (100)")
    sim.add_argument("--fps", type=_positive(float), default=10.0, help="frames per second (10)")
    sim.add_argument("--size", type=_size, default=(480, 320), help="WIDTHxHEIGHT")
    sim.add_argument("--workers", type=_positive(int), default=2, help="rendering processes")
    sim.add_argument(
        "--supersample",
        type=_positive(int),
        default=1,
        help="samples per pixel along each axis (2: 4x supersampling)",
    )
    sim.add_argument("--depth", action="store_true", help="also write per-frame depth maps")
    sim.add_argument(
        "--distortion", action="store_true", help="give the dashcams barrel lens distortion"
    )
    sim.add_argument(
        "--varied", action="store_true", help="domain randomisation (surfaces, shadows, dashcams)"
    )
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.set_defaults(func=_simulate)
    add_corpus_command(sub, _positive)

    add_train_command(sub, _positive)

    cal = sub.add_parser("calibrate", help="estimate a dashcam's camera from its video")
    cal.add_argument("video", help="the dashcam video (any container and codec LaneMap accepts)")
    cal.add_argument("--gps", help="the segment's GPS track (CSV or GPX), for metric scale")
    cal.add_argument(
        "--rz-min",
        type=float,
        default=0.03,
        help="least yaw per 0.1 s (rad) for a pair to count in the focal fit",
    )
    cal.add_argument("--checkpoint", help="depth/pose checkpoint (default: the shipped one)")
    cal.add_argument(
        "--json", action="store_true",
        help="print one JSON object, a camera file (README: The camera file) for detect --camera",
    )  # fmt: skip
    cal.add_argument("--plot", help="write the (r_z, f) calibration picture to this PNG")
    cal.set_defaults(func=_calibrate)

    det = sub.add_parser("detect", help="find the 3D lanes of an image or a video")
    det.add_argument("source", help="an image (PNG/JPEG) or a video")
    det.add_argument(
        "--camera", required=True,
        help="the camera file (README: The camera file): calibration.json or calibrate --json",
    )  # fmt: skip
    det.add_argument("--out", default="lanes", help="folder for the JSON files and the overlay")
    det.add_argument("--checkpoint", help="lane network checkpoint (default: the shipped one)")
    det.add_argument("--depth-checkpoint", help="depth network (default: the shipped one)")
    det.add_argument("--quiet", action="store_true", help="no progress bar")
    det.set_defaults(func=_detect)

    ev = sub.add_parser("eval", help="score 3D lane predictions with the OpenLane metric")
    ev.add_argument("--pred", required=True, help="folder of prediction JSON files")
    ev.add_argument("--gt", required=True, help="folder of OpenLane annotation JSON files")
    ev.add_argument("--list", required=True, help="the images to score, one path a line")
    ev.add_argument("--json", action="store_true", help="print one JSON object (fractions, m)")
    ev.set_defaults(func=_eval)
    add_service_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())

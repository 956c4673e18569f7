"""The worker decodes an upload in a child process with limits on its address space
(``RLIMIT_AS``), its CPU time and its wall time, so that a crafted file (a decoder bug, a
decompression bomb) costs the child, not the worker: the segment fails with the reason and
the worker takes its next task. The child checks the container and stream again
(``upload_checks``) before it decodes, and hands the frames back as a ``.npy`` file.

Run as ``python -m mapping_service.workers.video_sandbox JOB`` with JOB a JSON object (``video``,
``fps``, ``width``, ``height``, ``out``, ``limits``); it prints one JSON line (``fps``,
``every``, ``scale``)."""

from __future__ import annotations

import dataclasses
import json
import os
import resource
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mapping_service.segments.upload_checks import VideoLimits, container_of, open_video
from mapping_service.workers.stages import SegmentFailedError, WorkingFrames, read_working_frames


@dataclass(frozen=True)
class DecodeLimits:
    memory_bytes: int
    timeout_s: float
    video: VideoLimits

    @classmethod
    def of(cls, settings) -> DecodeLimits:
        return cls(
            settings.decode_memory_bytes, settings.decode_timeout_s, VideoLimits.of(settings)
        )


def _limit_child(memory_bytes: int, cpu_s: int):
    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (memory_bytes, memory_bytes))
        resource.setrlimit(resource.RLIMIT_CPU, (cpu_s, cpu_s + 5))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))

    return apply


#: The free space ``/dev/shm`` must have to take the frames (a container's is 64 MB unless
#: configured: then the data folder's disk takes them).
SHM_MIN_FREE = 4 * 1024**3


def _in_memory() -> Path | None:
    """A memory-backed folder for the frames handed back (``/dev/shm``), where it is big."""
    shm = Path("/dev/shm")
    if not (shm.is_dir() and os.access(shm, os.W_OK)):
        return None
    st = os.statvfs(shm)
    return shm / "lanemap" if st.f_bavail * st.f_frsize >= SHM_MIN_FREE else None


def decode_sandboxed(
    path: Path, fps: float, width: int, height: int, limits: DecodeLimits, tmp_dir: Path
) -> WorkingFrames:
    """``stages.read_working_frames`` in a limited child; ``SegmentFailedError`` when the
    file is refused or the child runs out of memory or time."""
    try:
        container_of(path)  # a file that is not a known container never reaches FFmpeg
    except ValueError as err:
        raise SegmentFailedError(str(err)) from None
    tmp_dir = _in_memory() or tmp_dir
    tmp_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=tmp_dir) as tmp:
        out = Path(tmp) / "frames.npy"
        job = {"video": str(path), "fps": fps, "width": width, "height": height,
               "out": str(out), "limits": dataclasses.asdict(limits.video)}  # fmt: skip
        argv = [sys.executable, "-m", __name__, json.dumps(job)]
        try:
            done = subprocess.run(
                argv, capture_output=True, text=True, timeout=limits.timeout_s,
                preexec_fn=_limit_child(limits.memory_bytes, int(limits.timeout_s) + 1),
            )  # fmt: skip
        except subprocess.TimeoutExpired:
            raise SegmentFailedError(
                f"decoding the video took longer than {limits.timeout_s:.0f} s; it was stopped"
            ) from None
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or ["(no message)"])[-1][:300]
            if done.returncode < 0 or "MemoryError" in done.stderr:
                raise SegmentFailedError(
                    f"decoding the video was stopped (signal or memory; the limit is "
                    f"{limits.memory_bytes} bytes): {last}"
                )
            code = done.returncode
            raise SegmentFailedError(f"the video cannot be decoded (exit {code}): {last}")
        meta = json.loads(done.stdout.strip().splitlines()[-1])
        # Mapped, not read: the pages are shared with the file (copied only if written), and
        # the mapping outlives the file's name, removed with the folder.
        frames = np.load(out, mmap_mode="c")
    return WorkingFrames(frames, meta["fps"], meta["every"], tuple(meta["scale"]))


def main(argv: list[str]) -> int:
    job = json.loads(argv[0])
    path = Path(job["video"])
    container, _ = open_video(path, VideoLimits(**job["limits"]))  # refuses: exits 1
    container.close()
    work = read_working_frames(path, job["fps"], job["width"], job["height"])
    np.save(job["out"], work.frames)
    print(json.dumps({"fps": work.fps, "every": work.every, "scale": list(work.scale)}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

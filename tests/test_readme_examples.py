"""The README as a new user follows it: every shell example of "Run it" and "The API", taken
from the README itself, run in order against a live embedded ``lanemap serve`` (the shipped
networks, SQLite, in-process workers), and the package installed in a fresh virtual
environment without the ``[dev]`` extra running ``lanemap demo`` to its end."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

from tests.conftest import REPO
from tests.service.live import free_port

README = REPO / "README.md"
BIN = Path(sys.executable).parent
#: Every request of the examples must succeed: curl exits non-zero on an HTTP error (and shows
#: the answer), so a 4xx or 5xx stops the script. The examples themselves are run unchanged.
HARNESS = 'set -euo pipefail\ncurl() { command curl --fail-with-body --show-error -s "$@"; }\n'


def section(name: str) -> str:
    text = README.read_text()
    start = text.index(f"\n## {name}\n")
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else None]


def shell_blocks(text: str) -> list[str]:
    return re.findall(r"```bash\n(.*?)```", text, flags=re.S)


def clean_env(**extra: str) -> dict:
    """The user's environment: no LaneMap settings of the test run's, the venv first on PATH."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("LANEMAP_")}
    env["PATH"] = f"{BIN}:{env.get('PATH', '/usr/bin:/bin')}"
    return {**env, **extra}


def test_the_api_examples_run_as_written_against_a_live_server(tmp_path):
    (install,) = shell_blocks(section("Run it"))
    assert install.strip().endswith("&& lanemap serve")  # what this test starts, below
    script = "\n".join(shell_blocks(section("The API")))
    assert "lanemap keys create" in script and "/segments" in script
    port = free_port()
    env = clean_env()
    log = (tmp_path / "serve.log").open("wb")
    serve = [str(BIN / "lanemap"), "serve", "--port", str(port)]
    server = subprocess.Popen(serve, cwd=tmp_path, env=env, stdout=log, stderr=log)
    try:
        wait = f"until curl -s http://127.0.0.1:{port}/healthz >/dev/null; do sleep 0.5; done\n"
        body = script.replace("127.0.0.1:8000", f"127.0.0.1:{port}")
        done = subprocess.run(
            ["bash", "-c", HARNESS + wait + body], cwd=tmp_path, env=env, capture_output=True,
            text=True, timeout=900,
        )  # fmt: skip
    finally:
        server.terminate()
        server.wait(timeout=60)
    serve_log = (tmp_path / "serve.log").read_text(errors="replace")[-3000:]
    assert done.returncode == 0, (done.stdout[-3000:], done.stderr[-3000:], serve_log)
    assert '"status":"mapped"' in done.stdout  # the drive went all the way through
    assert '"camera_source":"segment"' in done.stdout  # its own camera, fitted from the turn
    assert (tmp_path / "map.osm").read_text().startswith("<?xml")


def test_a_fresh_install_without_the_dev_extra_runs_the_demo(tmp_path):
    """The README's install command in a clean copy of the repository, with the demo in place
    of the server: what a new user runs first."""
    (install,) = shell_blocks(section("Run it"))
    command = install.strip().removesuffix("&& lanemap serve")
    assert "[dev]" not in command
    copy = tmp_path / "lanemap"
    files = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"], cwd=REPO, capture_output=True, text=True
    ).stdout.split()
    for name in files:
        if (REPO / name).is_file():
            (copy / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, copy / name)
    env = {k: v for k, v in clean_env().items() if k not in ("VIRTUAL_ENV", "PYTHONPATH")}
    # The machine's own PATH, without this test run's virtual environment.
    env["PATH"] = ":".join(p for p in os.environ["PATH"].split(":") if Path(p) != BIN)
    demo = f"lanemap demo --frames 40 --port {free_port()}"
    done = subprocess.run(
        ["bash", "-c", f"set -euo pipefail\n{command}&& {demo}"], cwd=copy, env=env,
        capture_output=True, text=True, timeout=1500,
    )  # fmt: skip
    assert done.returncode == 0, (done.stdout[-3000:], done.stderr[-3000:])
    out = done.stdout
    assert "made an API key for the demo (shown once): lm_" in out
    assert "camera: fx" in out and "lane observations" in out
    assert re.search(r"(white|yellow|kerb|unknown|other)", out)  # categories by name

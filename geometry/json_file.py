"""A user's JSON file, read with errors that name the file and say what is wrong with it."""

from __future__ import annotations

import json
from pathlib import Path


def read_json(path: Path, error: type[Exception]):
    """The parsed content of ``path``; ``error(message)`` if it is missing or not JSON."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise error(f"{path}: not JSON ({e})") from None

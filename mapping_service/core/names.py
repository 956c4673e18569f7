"""What a name given by a user (an API key's, a device's) may hold: printable text. Control
characters (NUL among them, which PostgreSQL refuses in text) and line breaks would corrupt
logs and exports."""

from __future__ import annotations

import unicodedata

#: Unicode categories refused: controls, format characters, line and paragraph separators.
REFUSED = ("Cc", "Cf", "Zl", "Zp")


def unprintable(text: str) -> str | None:
    """Why ``text`` cannot be stored as a name, or None."""
    bad = next((c for c in text if unicodedata.category(c) in REFUSED), None)
    return None if bad is None else f"contains the control character U+{ord(bad):04X}"

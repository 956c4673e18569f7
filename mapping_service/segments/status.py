"""A segment's status, the one definition: the database stores it, the API answers it, the
workers move it on, the client waits for a final one."""

from __future__ import annotations

from enum import StrEnum


class Status(StrEnum):
    UPLOADED = "uploaded"
    CALIBRATING = "calibrating"
    CALIBRATED = "calibrated"
    DETECTING = "detecting"
    MAPPED = "mapped"
    FAILED = "failed"
    INSUFFICIENT_ROTATION = "insufficient_rotation"
    DELETED = "deleted"  # its contributor's data was deleted


FINAL = (Status.MAPPED, Status.FAILED, Status.INSUFFICIENT_ROTATION, Status.DELETED)

"""Frames of a segment with its detected lanes drawn on them, for the web page.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-15
"""

import sqlalchemy as sa

from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "segment_frames",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("segment_id", sa.String(32), sa.ForeignKey("segments.id"), nullable=False),
        sa.Column("frame_index", sa.Integer, nullable=False),
        sa.Column("t_s", sa.Float, nullable=False),
        sa.Column("lanes", sa.Integer, nullable=False),
        sa.Column("blob_key", sa.String(100), nullable=False),
        sa.UniqueConstraint("segment_id", "frame_index", name="uq_segment_frame"),
    )
    op.create_index("ix_segment_frames_segment_id", "segment_frames", ["segment_id"])


def downgrade() -> None:
    op.drop_index("ix_segment_frames_segment_id", "segment_frames")
    op.drop_table("segment_frames")

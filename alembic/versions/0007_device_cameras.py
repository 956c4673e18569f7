"""Known cameras: one per contributor and device, used instead of a fitted one.

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-17
"""

import sqlalchemy as sa

from alembic import op

revision = "0007"
down_revision = "0006"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "device_cameras",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("contributor_id", sa.Integer, sa.ForeignKey("contributors.id"), nullable=False),
        sa.Column("device_id", sa.String(200), nullable=False),
        sa.Column("camera", sa.JSON, nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("updated_at", sa.DateTime(timezone=True), nullable=False),
        sa.UniqueConstraint("contributor_id", "device_id", name="uq_device_camera"),
    )


def downgrade() -> None:
    op.drop_table("device_cameras")

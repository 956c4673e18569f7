"""Blobs held by uploads in flight, so that a refused upload never deletes shared bytes.

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-16
"""

import sqlalchemy as sa

from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "blob_holds",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("holder", sa.String(64), nullable=False),
        sa.Column("blob_key", sa.String(100), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_index("ix_blob_holds_holder", "blob_holds", ["holder"])
    op.create_index("ix_blob_holds_blob_key", "blob_holds", ["blob_key"])


def downgrade() -> None:
    op.drop_index("ix_blob_holds_blob_key", "blob_holds")
    op.drop_index("ix_blob_holds_holder", "blob_holds")
    op.drop_table("blob_holds")

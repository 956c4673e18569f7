"""API key scopes: what each key may do (``upload``, ``read``, ``admin``, comma-separated).
Keys made before scopes existed keep what they could do: upload and read.

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-15
"""

import sqlalchemy as sa

from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("contributors") as batch:
        batch.add_column(
            sa.Column("scopes", sa.String(64), nullable=False, server_default="upload,read")
        )


def downgrade() -> None:
    with op.batch_alter_table("contributors") as batch:
        batch.drop_column("scopes")

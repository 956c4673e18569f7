"""Map cells: each map lane belongs to the fixed cell that fused it (``fusion.cells``), and
each segment's stored lines say which cells they come near (``segment_cells``), so that an
upload re-fuses only the cells it drove through, each from the segments in it. Lanes fused
before, by whole overlapping areas, belong to no cell: they go, and their segments wait for
fusion again (status ``detecting`` with every frame done, which the reconciler sends to
fusion), so the map is rebuilt cell by cell from the stored observations.

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-21
"""

import sqlalchemy as sa

from alembic import op

revision = "0008"
down_revision = "0007"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("map_lanes", sa.Column("cell", sa.String(32)))
    op.create_index("ix_map_lanes_cell", "map_lanes", ["cell"])
    op.create_table(
        "segment_cells",
        sa.Column("segment_id", sa.String(32), sa.ForeignKey("segments.id"), primary_key=True),
        sa.Column("cell", sa.String(32), primary_key=True),
    )
    op.create_index("ix_segment_cells_cell", "segment_cells", ["cell"])
    op.execute("DELETE FROM map_lane_sources")
    op.execute("DELETE FROM map_lanes")
    op.execute(
        "UPDATE segments SET status = 'detecting', stage_done = stage_total WHERE status = 'mapped'"
    )


def downgrade() -> None:
    op.drop_index("ix_segment_cells_cell", "segment_cells")
    op.drop_table("segment_cells")
    op.drop_index("ix_map_lanes_cell", "map_lanes")
    op.drop_column("map_lanes", "cell")  # SQLite 3.35+ drops it in place (its triggers stay)

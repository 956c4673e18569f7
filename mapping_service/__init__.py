"""The LaneMap service: API, database, workers, fusion and the ``lanemap`` command."""

"""The one reference implementation of every geometric operation in LaneMap (numpy only)."""

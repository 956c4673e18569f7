"""Per-segment camera self-calibration: the focal-length fit and the ground-plane extrinsics.

Pure numpy/scipy; never imports torch, sqlalchemy, fastapi or pydantic.
"""

"""Depth3DLane and the self-supervised depth/pose/intrinsics networks (torch).

The service reaches this package only through ``model.inference``.
"""

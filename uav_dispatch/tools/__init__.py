"""Baselines: policies, training, evaluation and benchmarks built on ``uav_dispatch``.

This is the top layer: it drives the environments and may import anything below it.
"""

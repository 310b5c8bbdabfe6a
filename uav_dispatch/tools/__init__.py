"""Tools: the work behind the ``uav-dispatch`` subcommands (evaluation, training, benchmarks,
the demo). This is the top layer: it drives environments and policies and may import anything
below it.
"""

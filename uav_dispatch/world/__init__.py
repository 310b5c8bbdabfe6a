"""World layer: obstacle fields, their generators and map loaders (numpy only)."""

from uav_dispatch.world.field import Field, as_generator

__all__ = ["Field", "as_generator"]

"""World layer: obstacle fields, their generators and map loaders (numpy only)."""

from uav_dispatch.world.field import Field, as_generator
from uav_dispatch.world.generators import (
    GENERATORS,
    city_field,
    clustered_field,
    make_field,
    rooms_field,
    uniform_field,
)

__all__ = [
    "GENERATORS",
    "Field",
    "as_generator",
    "city_field",
    "clustered_field",
    "make_field",
    "rooms_field",
    "uniform_field",
]

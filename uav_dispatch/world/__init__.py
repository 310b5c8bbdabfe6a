"""World layer: obstacle fields, their generators and map loaders (numpy only)."""

from uav_dispatch.world.field import MAPS_DIR, Field, as_generator, map_names, map_path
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
    "MAPS_DIR",
    "Field",
    "as_generator",
    "city_field",
    "clustered_field",
    "make_field",
    "map_names",
    "map_path",
    "rooms_field",
    "uniform_field",
]

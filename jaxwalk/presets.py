"""Built-in walkers: the paper's GB/T 17245-2004 adult female."""

from ._presets import gb_female as gb_female
from ._presets import leg_properties as leg_properties

__all__ = ["gb_female", "leg_properties"]

"""Built-in walkers: the paper's GB/T 17245-2004 adult female, and walkers from a
person's height and mass (de Leva 1996)."""

from ._presets import DE_LEVA as DE_LEVA
from ._presets import from_body as from_body
from ._presets import gb_female as gb_female
from ._presets import leg_properties as leg_properties

__all__ = ["DE_LEVA", "from_body", "gb_female", "leg_properties"]

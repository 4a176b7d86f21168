"""Walker models: one concept a file.

`MODELS` is the registry: each walker's `kind` (its name on the command line and
in parameter files) to its class. A new walker is one new file (a final
`AbstractWalker` subclass with a `kind`) and one entry here; see
docs/architecture.md.
"""

from ._abstract import AbstractWalker
from ._compass import CompassWalker
from ._kneed import KneedWalker
from ._simplest import SimplestWalker
from ._validate import rule_errors

__all__ = [
    "MODELS",
    "AbstractWalker",
    "CompassWalker",
    "KneedWalker",
    "SimplestWalker",
    "rule_errors",
]

MODELS: dict[str, type[AbstractWalker]] = {
    cls.kind: cls for cls in (KneedWalker, CompassWalker, SimplestWalker)
}

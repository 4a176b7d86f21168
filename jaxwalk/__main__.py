"""`python -m jaxwalk`: the console script."""

from ._cli import console

console()

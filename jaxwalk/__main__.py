"""`python -m jaxwalk`: the console script."""

from ._apps._cli import console

console()

"""Applications of the library, above the core: the paper's study (`reproduce`:
`_figures` defines it, `_reproduce` runs it, `_report` writes it) and the `jaxwalk`
command (`_cli`). Nothing below this package imports from it."""

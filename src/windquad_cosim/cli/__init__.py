"""The `windquad` command line: one module per command group, each thin, importing
the layers below only when its command runs (as FMPy's CLI does).

May import every other layer; nothing imports it."""

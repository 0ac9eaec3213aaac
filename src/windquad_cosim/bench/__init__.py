"""Benchmarks (`make bench`): the master's cost per step against plain fmpy and
libcosim, and campaign throughput.

May import: `windquad_cosim.campaign`, `windquad_cosim.master`, `windquad_cosim.errors`,
`windquad_cosim.paths`, through their public APIs. Never the study or cli layers."""

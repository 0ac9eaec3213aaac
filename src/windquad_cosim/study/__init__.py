"""Studies built on campaigns: the monolithic (continuous-time) reference, the
step-size accuracy study, the paper reproduction and the reports (report.py,
reproduction.py), written through document.py (blocks, Markdown and HTML) with the
figures of figures.py.

May import: `windquad_cosim.campaign`, `windquad_cosim.master`, `windquad_cosim.fmubuild`
(model declarations), `windquad_cosim.errors`, `windquad_cosim.paths`.
Never the bench or cli layers."""

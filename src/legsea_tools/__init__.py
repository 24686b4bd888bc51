"""legsea_tools: this project's tooling on top of the generic master (layer 4).

Building the FMUs from their sources, the walking scenario, metrics, plots,
the step-size stability study and the benchmark. The master (``cosim``)
does not import this package except from its command line, which offers
these project commands next to the generic ones.

Files the build needs are found by :mod:`legsea_tools.resources` (a source
checkout, or the installed package's data). ``ROOT`` is kept as a name for
the project folder that holds ``fmus/`` and ``scenarios/``: the checkout, or
for a regular install the per-user folder of ``resources.installed_home()``
(docs/architecture.md, "Installed vs checkout").
"""


def __getattr__(name):
    if name == "ROOT":
        from .resources import project_dir, scenarios_dir
        scenarios_dir()          # installed: the packaged system files next to fmus/
        return project_dir()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

"""Sweeps and Monte Carlo runs of scenarios and slews on dask.distributed (``vscmg sweep``; docs/sweeps.md).

    from vscmg.sweep import load_sweep, run_sweep, run_alone, summary_text, plot_sweep

    sweep = load_sweep("examples/sweeps/jitter_monte_carlo.toml")   # spec: keys, grid, draws, figures
    outcome = run_sweep(sweep, "jitter_mc.parquet")                 # LocalCluster, or client= / scheduler=
    print(summary_text(sweep, outcome))
    plot_sweep(sweep, outcome.rows, "jitter_mc.png")
    row = run_alone(sweep, sweep.cases()[0])                        # one case in this process, no Dask

Modules: ``spec`` (the sweep file, cases, hashes), ``cases`` (one case, per-process model store),
``modelcache`` (one compiled model per shape, shipped to workers), ``engine``
(Dask: cluster, plugin, submission, journal, resume), ``results`` (Parquet/CSV), ``figures``,
``slew`` (cases through vscmg.ocp), ``summary`` (table and plots), ``cli``.
"""

_EXPORTS = {"load_sweep": "spec", "Sweep": "spec", "Case": "spec", "run_sweep": "engine",
            "SweepOutcome": "engine", "local_cluster": "engine", "run_alone": "engine", "summary_text": "summary",
            "plot_sweep": "summary"}

__all__ = sorted(_EXPORTS)


def __getattr__(name):  # lazy: importing vscmg.sweep does not import dask
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    raise AttributeError(name)

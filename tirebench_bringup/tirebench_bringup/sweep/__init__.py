"""Parameter sweeps: many offline closed-loop runs from one spec, results as data.

``tirebench sweep SPEC.yaml --out DIR`` (:mod:`.cli`); the spec format is
:mod:`.spec`, one run :mod:`.runs` (its bench :mod:`.bench`, its row :mod:`.rows`), the
cache :mod:`.cache`, the engine (serial or Dask) :mod:`.engine`, the table, figures and
report :mod:`.results`, spot checks over DDS :mod:`.verify`.  ``load_sweep(DIR)`` reads a
sweep's table as a pandas DataFrame.
"""

from tirebench_bringup.sweep.results import load_series, load_sweep

__all__ = ["load_series", "load_sweep"]

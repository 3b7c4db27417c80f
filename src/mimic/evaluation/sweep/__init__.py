"""Sweeps: train and evaluate every run of a spec on a local process pool or a Ray cluster.

One module per job:

- ``plan``: a spec expanded into runs, their folders, resume (which runs are complete), the
  training tasks they form and the datasets they need;
- ``execute``: one training task, trained and evaluated (the same function on every backend);
- ``backends``: where tasks run (a local process pool, a Ray cluster) and with how many cores;
- ``results``: the results table (one row per run), written and read back;
- ``run``: ``run_sweep``, which ties them together.
- ``describe``: what ``mimic sweep`` prints (the dry run, the settings check, the summary).

Layout of the output folder ``OUT``::

    OUT/plan.json                 the expanded runs (id, group, dataset, settings)
    OUT/datasets/NAME/            datasets the sweep simulated (when the spec has no path)
    OUT/recordings/NAME.bag       their simulated recordings
    OUT/runs/RUN_ID/policy/       the trained policy (mimic.policies run folder)
    OUT/runs/RUN_ID/metrics_SPLIT.json (+ _per_demo.csv)   evaluation of each split
    OUT/runs/RUN_ID/result.json   settings, timings, metrics: written atomically, LAST
    OUT/runs/RUN_ID/error.json    why a run failed (the sweep goes on with the others)
    OUT/results.parquet, OUT/results.csv   one row per run: settings as columns, training
                                  time, every metric of every split (``val_throw_error``...)

A run is complete when its ``result.json`` exists; a rerun of the sweep skips complete runs, so a
crashed or interrupted sweep resumes where it stopped.

Epoch-prefix sharing: pending runs that differ only in ``epochs`` (same dataset, every other
setting equal) form one *training task*. The learning rate is constant and the shuffling seeded,
so the first N epochs of the longest run are the N-epoch run (``mimic.policies.train``'s
``snapshots``): the task trains only its longest incomplete run, writes each shorter run's policy
folder at its epoch count and evaluates it (its result.json is written right then, while
training goes on), then evaluates the longest. The paper regimen's 84 runs are 28 tasks. In a
run's result.json, ``train_seconds`` is the training time up to its own epoch count (what
training it alone costs), ``wall_seconds``/``cpu_seconds`` are what the task spent since the
previous run of the task finished (so they add up to the sweep's cost), ``snapshot_of`` names the
run whose training produced it (null when it was trained as itself) and ``worker`` says where it
ran (host, process id, Ray node id on the Ray backend).
"""

from mimic.evaluation.sweep.results import load_table
from mimic.evaluation.sweep.run import SweepSummary, run_sweep
from mimic.evaluation.sweep.schedule import SweepPlan, plan_sweep

__all__ = ["SweepPlan", "SweepSummary", "load_table", "plan_sweep", "run_sweep"]

"""Studies: parameter sweeps, gain tuning (Optuna) and disturbance studies of many runs.

* :mod:`.spec`     - the files: sweep, tuning and battery schemas (pydantic), value expressions;
* :mod:`.expand`   - axes to points (grid, zip, random, repeats; seeds from SeedSequence);
* :mod:`.plan`     - points to validated runs with content-hash ids (before anything runs);
* :mod:`.worker`   - one run in a worker process (kernels loaded once per process);
* :mod:`.store`    - the study folder: lock, description, table, run folders and their states;
* :mod:`.campaign` - executors (local process pool, Dask) and the loop: resume, failure policy, stop;
* :mod:`.runner`   - opening a folder (resume, refuse, start over) and running a list of runs;
* :mod:`.sweep`, :mod:`.tune`, :mod:`.disturb` - the three kinds of study;
* :mod:`.tables`   - terminal and Markdown tables;  :mod:`.cli` - the commands.

A study folder is what :mod:`nfexp.review` reads: ``sweep.json`` + ``summary.parquet`` (sweeps,
tuning) or ``study.json`` + ``study.parquet`` (disturbance studies), the run folders inside.
"""

"""Experiments on the suite and the controllers. Only the command line (:mod:`dirigid_suite.cli`) and the
``tools/`` scripts import this subpackage; every episode runs through
:func:`dirigid_suite.rollout.run_episode`, observed by what :mod:`.instruments` provides.

- the commands: :mod:`.compare` (``dirigid compare``, figures in :mod:`.compare_plots`, parameter
  grids in :mod:`.sweeps`, the Ray backend in :mod:`.ray_backend`, timed against the local pool by
  :mod:`.sweep_backends`),
  :mod:`.sim_speed` (``dirigid bench``, ``tools/bench_sim.py``), :mod:`.reproduce` (``dirigid
  reproduce``; its ``REPORT.md`` sections in :mod:`.report`);
- the paper's experiments: :mod:`.model_accuracy` (Fig. 4, 5, on the measurement of
  :mod:`.model_error`), :mod:`.stretching` (Fig. 7), :mod:`.task_performance` (Fig. 8, 9),
  :mod:`.timing` (Table I), :mod:`.bench_models` (Table II), their shared pieces in
  :mod:`.paper_common` and the paper's own numbers in :mod:`.paper_numbers`;
- beyond the paper: :mod:`.hold_taut`, :mod:`.stretching_study` (on :mod:`.extra_scenes` too),
  :mod:`.arm_tracking`, :mod:`.bench_recording`, and :mod:`.docs` (the README's tables);
- :mod:`.command_line`: the argument types and options shared by ``dirigid`` and the ``tools/`` scripts;
- the one of each: :mod:`.progress` (tqdm on stderr), :mod:`.figures` (Agg figures, no pyplot),
  :mod:`.io` (the JSON writer).
"""

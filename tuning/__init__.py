"""mjx_push.tuning (lives in tuning/ at the repository top level): gradient-based gain tuning.

``mjx-push tune SPEC.yaml --out DIR [--resume]`` (:mod:`.cli`); docs/tuning.md describes the job.

* the spec: :mod:`.spec` (the validated ``TuneSpec``), :mod:`.settings` (its settings blocks), :mod:`.free`
  (which gains are tuned), :mod:`.groups` (trial groups: grids, or samples from distributions), :mod:`.extends`;
* the trials: :mod:`.sampling` (drawing them), :mod:`.generated` (random convex prisms), :mod:`.disjoint`
  (held-out trials training never saw);
* :mod:`.params` -- ``theta`` -> controller gains (free entries, transforms, per-surface sets); gain schedules
  are :mod:`mjx_push.schedule`; :mod:`.loss` -- the smooth per-trial loss;
* :mod:`.problem` -- rows, plans and their execution; :mod:`.mjx_problem` (MJX) and :mod:`.toy` (an analytic
  stand-in); :mod:`.programs` -- the compiled primal, forward- and reverse-mode programs;
* :mod:`.estimators` -- pathwise, smoothed pathwise, smoothed (antithetic) and finite-difference gradients;
  :mod:`.check` -- the estimator check; :mod:`.evidence` -- the measured order ``estimator: auto`` tries;
  :mod:`.efficiency` -- sample efficiency (held-out loss against trials simulated);
* :mod:`.tuner` -- the optimisation loop (:mod:`.optim`, :mod:`.checkpoints`), :mod:`.final` -- the final
  comparison, :mod:`.stats`, :mod:`.report` and :mod:`.figures` -- report.md and its figures, :mod:`.outputs`.
"""

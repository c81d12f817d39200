"""mjx_push.tuning (lives in tuning/ at the repository top level): gradient-based gain tuning.

``mjx-push tune SPEC.yaml --out DIR [--resume]`` (:mod:`.cli`); docs/tuning.md describes the job.

* :mod:`.spec` -- the tuning spec (YAML), validated;
* :mod:`.params` -- ``theta`` -> controller gains (free entries, transforms, per-surface sets);
* :mod:`mjx_push.schedule` (beside the controller) -- gain scheduling, near/far gain sets blended by
  the distance to the target; the tuner shapes them;
* :mod:`.loss` -- the smooth per-trial loss;
* :mod:`.problem` -- trial pools and batched evaluation (MJX, and an analytic stand-in);
* :mod:`.estimators` -- pathwise (forward mode), smoothed (antithetic) and finite-difference gradients;
* :mod:`.check` -- the estimator check against central differences;
* :mod:`.tuner` -- the optimisation loop with Orbax checkpoints; :mod:`.report` -- report.md.
"""

# gpu_general.yaml at a 2-core CPU's size: the same distributions, generated prisms and report set, a handful of
# trials and two steps. It shows the job; it tunes nothing. Not quick on a shared 2-core CPU: the estimator
# check's FD rows over 18 coordinates dominate (benchmarks/RESULTS.md, Gradients).
#   mjx-push tune tuning/examples/cpu_general_quick.yaml --out out/general_quick
extends: gpu_general.yaml
name: cpu_general_quick
max_moves: 40
train: {sample: 12, objects: [blue_square], generated: {count: 2}}
heldout: {sample: 6, generated: {count: 2}}
report_heldout: {sample: 6, generated: {count: 2, sides: [5, 8]}}
check: {settings: 2, trials: 3, pairs: 2}
estimator: {pairs: 1}
batch_size: 6
steps: 2
eval_every: 1
chunk: 16
jvp_chunk: 16
primal_via_jvp: true    # one compile (the forward-mode program) serves every call
fast_compile: true
time_budget_s: null

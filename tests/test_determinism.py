"""Deterministic GPU ops: the switch, its environment variable, the CLI flag, and the benchmark's repeat check."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from mjx_push import cli, determinism, trial

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import speed_tuning  # noqa: E402


@pytest.mark.parametrize(
    "value, want", [("1", True), ("true", True), ("ON", True), ("0", False), ("off", False), ("", False)]
)
def test_requested_reads_the_variable(monkeypatch, value, want):
    monkeypatch.setenv(determinism.ENV, value)
    assert determinism.requested() is want


def test_requested_refuses_other_values_naming_the_variable(monkeypatch):
    monkeypatch.setenv(determinism.ENV, "maybe")
    with pytest.raises(ValueError, match="MJX_PUSH_DETERMINISTIC='maybe'.*allowed values"):
        determinism.requested()


@pytest.mark.parametrize(
    "flags, want",
    [
        ("", False),
        ("--xla_gpu_deterministic_ops=true", True),
        ("--a=1 --xla_gpu_deterministic_ops=true --xla_gpu_deterministic_ops=false", False),
        ("--xla_gpu_deterministic_ops=false --xla_gpu_deterministic_ops=1", True),
    ],
)
def test_active_takes_the_last_word(monkeypatch, flags, want):
    monkeypatch.setenv("XLA_FLAGS", flags)
    assert determinism.active() is want


def test_enable_after_the_backend_started_refuses(monkeypatch):
    import jax.numpy as jnp

    jnp.zeros(1).block_until_ready()  # the backend exists in this process now
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=false")
    with pytest.raises(RuntimeError, match="before jax creates its backend"):
        determinism.enable()
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_enable_fast_math=false", "nothing half-written"


def test_cli_refuses_a_bad_variable(monkeypatch, capsys):
    monkeypatch.setenv(determinism.ENV, "sometimes")
    assert cli.main(["run", "--help"]) == 2
    assert "MJX_PUSH_DETERMINISTIC" in capsys.readouterr().err


def test_enable_before_jax_sets_the_flag_and_jax_runs():
    """As ``mjx-push --deterministic`` does it: the flag is in XLA_FLAGS before the backend starts, XLA accepts it."""
    code = textwrap.dedent(
        """
        import os
        from mjx_push import determinism
        determinism.enable()
        determinism.enable()  # a second call adds nothing
        import jax, jax.numpy as jnp
        assert float(jnp.sum(jnp.arange(4.0))) == 6.0
        print("FLAGS", os.environ["XLA_FLAGS"], determinism.active())
        """
    )
    env = dict(os.environ, JAX_PLATFORMS="cpu", XLA_FLAGS="--xla_cpu_enable_fast_math=false")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "FLAGS --xla_cpu_enable_fast_math=false --xla_gpu_deterministic_ops=true True" in r.stdout, r.stdout


def _res(n, rng):
    T = np.tile(np.eye(4, dtype=np.float32), (n, 1, 1))
    T[:, :3, 3] = rng.normal(0, 100, (n, 3))
    return {"T_object_w": T, "status": np.full(n, trial.REACHED), "y_targ_mm": rng.uniform(0, 3, n).astype(np.float32)}


def test_repeat_diff_counts_identical_and_parted_trials():
    rng = np.random.default_rng(0)
    a = _res(4, rng)
    assert speed_tuning.repeat_diff(a, a)["bitwise_identical_fraction"] == 1.0
    b = {k: v.copy() for k, v in a.items()}
    b["T_object_w"][1, 0, 3] += 3.0  # 3 mm along x
    b["y_targ_mm"][1] += 0.5
    b["status"][2] = trial.LOST_CONTACT
    d = speed_tuning.repeat_diff(a, b)
    assert d["bitwise_identical_fraction"] == 0.75
    assert d["same_status_fraction"] == 0.75
    assert d["final_object_diff_mm_max"] == pytest.approx(3.0, abs=1e-4)
    assert d["final_object_diff_mm_mean"] == pytest.approx(0.75, abs=1e-4)
    assert d["y_targ_abs_diff_mm_max"] == pytest.approx(0.5, abs=1e-5)


def test_cli_flag_in_a_process_whose_backend_started_says_how(monkeypatch, capsys):
    import jax.numpy as jnp

    jnp.zeros(1).block_until_ready()
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    monkeypatch.delenv(determinism.ENV, raising=False)
    assert cli.main(["--deterministic", "run", "--help"]) == 2
    assert "MJX_PUSH_DETERMINISTIC=1" in capsys.readouterr().err


def test_cli_flag_is_taken_before_the_subcommand():
    """``mjx-push --deterministic tune --help``: the flag is consumed and the subcommand's own parser runs."""
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    env.pop(determinism.ENV, None)
    r = subprocess.run(
        [sys.executable, "-m", "mjx_push.cli", "--deterministic", "tune", "--help"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "usage: mjx-push tune" in r.stdout

"""``tune`` on several processes: the same search, evaluation for evaluation, as on one; and a
worker that fails or dies is an error, not a wrong result."""

from __future__ import annotations

import os
import signal

import pytest

from batchstill import tuning

SCENARIOS = ("servo", "heat-step", "noisy-servo")


def test_tuning_on_two_processes_is_the_same_search_as_on_one(monkeypatch):
    import concurrent.futures.process as cfp

    one = tuning.tune("cgmc_ase", scenarios=SCENARIOS, max_evals=8, workers=1)
    two = tuning.tune("cgmc_ase", scenarios=SCENARIOS, max_evals=8, workers=2)
    assert two.history == one.history  # every evaluation's constants, ISEs, TVs and objective, exactly
    assert two.as_dict() == one.as_dict()
    # and a two-process search runs its evaluations on the workers (the submissions, counted)
    submitted = []

    submit = cfp.ProcessPoolExecutor.submit

    def spy(self, fn, *a, **k):
        submitted.append(fn.__name__)
        return submit(self, fn, *a, **k)

    monkeypatch.setattr(cfp.ProcessPoolExecutor, "submit", spy)
    tuning.tune("cgmc_ase", scenarios=SCENARIOS, max_evals=3, workers=2)
    assert submitted == ["_evaluate_in_worker"] * 3 * len(SCENARIOS)


@pytest.mark.parametrize("workers", [0, -2, 2.5, True, "2", 1025])
def test_tunings_workers_must_be_a_count_of_processes(workers):
    with pytest.raises(ValueError, match=r"workers = .* must be an integer in \[1, 1024\]"):
        tuning.tune("cgmc_ase", scenarios=SCENARIOS, max_evals=3, workers=workers)


def _breaking(kind):
    real = tuning.run_metrics

    def run(scn, run_name, control=None):
        if scn.id == "noisy-servo" and run_name == "cgmc_ase":  # an evaluation, in a worker
            if kind == "dies":
                os.kill(os.getpid(), signal.SIGKILL)
            raise ArithmeticError("noisy-servo could not be computed")
        return real(scn, run_name, control)

    return run


@pytest.mark.parametrize("kind", ["raises", "dies"])
def test_a_tuning_worker_that_fails_or_dies_is_an_error(monkeypatch, kind):
    monkeypatch.setattr(tuning, "run_metrics", _breaking(kind))  # the forked workers inherit it
    if kind == "raises":  # the worker's error, as one process would raise it
        with pytest.raises(ArithmeticError, match="noisy-servo could not be computed"):
            tuning.tune("cgmc_ase", scenarios=SCENARIOS, max_evals=3, workers=2)
    else:
        with pytest.raises(RuntimeError, match=r"a worker process died \(killed by SIGKILL\); the tuning stops"):
            tuning.tune("cgmc_ase", scenarios=SCENARIOS, max_evals=3, workers=2)

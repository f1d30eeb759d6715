"""``tune`` on several processes: the same search, evaluation for evaluation, as on one; and a
worker that fails or dies is an error, not a wrong result.  What forks runs in a new
interpreter (``in_new_process``): a process with another thread runs everything itself."""

from __future__ import annotations

import json

import pytest

from batchstill import tuning

SCENARIOS = ("servo", "heat-step", "noisy-servo")


@pytest.mark.system
def test_tuning_on_two_processes_is_the_same_search_as_on_one(in_new_process):
    said = json.loads(in_new_process(f"""
        import json
        import concurrent.futures.process as cfp
        from batchstill import tuning

        one = tuning.tune("cgmc_ase", scenarios={SCENARIOS!r}, max_evals=8, workers=1)
        submitted, submit = [], cfp.ProcessPoolExecutor.submit

        def spy(self, fn, *a, **k):
            submitted.append(fn.__name__)
            return submit(self, fn, *a, **k)

        cfp.ProcessPoolExecutor.submit = spy
        two = tuning.tune("cgmc_ase", scenarios={SCENARIOS!r}, max_evals=8, workers=2)
        # every evaluation's constants, ISEs, TVs and objective, exactly (repr: every digit)
        print(json.dumps({{"same": repr(two.history) == repr(one.history) and two.as_dict() == one.as_dict(),
                           "evaluations": len(one.history), "submitted": submitted}}))
        """))
    assert said["same"] and said["evaluations"] == 8
    assert said["submitted"] == ["_evaluate_in_worker"] * 8 * len(SCENARIOS)  # all on the workers


@pytest.mark.parametrize("workers", [0, -2, 2.5, True, "2", 1025])
def test_tunings_workers_must_be_a_count_of_processes(workers):
    with pytest.raises(ValueError, match=r"workers = .* must be an integer in \[1, 1024\]"):
        tuning.tune("cgmc_ase", scenarios=SCENARIOS, max_evals=3, workers=workers)


@pytest.mark.system
@pytest.mark.parametrize("kind", ["raises", "dies"])
def test_a_tuning_worker_that_fails_or_dies_is_an_error(in_new_process, kind):
    said = in_new_process(f"""
        import os, signal
        from batchstill import tuning
        real, command = tuning.run_metrics, os.getpid()

        def run(scn, run_name, control=None, seeds=1):  # the forked workers inherit it
            if scn.id == "noisy-servo" and run_name == "cgmc_ase":  # an evaluation
                assert os.getpid() != command, "an evaluation ran in the command's process"
                if {kind!r} == "dies":
                    os.kill(os.getpid(), signal.SIGKILL)
                raise ArithmeticError("noisy-servo could not be computed")
            return real(scn, run_name, control, seeds)

        tuning.run_metrics = run
        try:
            tuning.tune("cgmc_ase", scenarios={SCENARIOS!r}, max_evals=3, workers=2)
        except Exception as err:
            print(type(err).__name__ + ": " + str(err))
        """)
    if kind == "raises":  # the worker's error, as one process would raise it
        assert said.strip() == "ArithmeticError: noisy-servo could not be computed"
    else:
        assert said.strip() == "RuntimeError: a worker process died (killed by SIGKILL); the tuning stops"


def test_a_training_set_with_noise_seeds_takes_the_medians_over_them():
    """``seeds``: a noisy scenario of the training set runs its first seeds, and the objective
    reads the median ISE and reflux variation; a noise-free scenario runs once."""
    import dataclasses

    import numpy as np

    from batchstill.scenarios import get_scenario

    scn = get_scenario("noisy-servo")
    one = [tuning.run_metrics(dataclasses.replace(scn, schedule=dataclasses.replace(
        scn.schedule, noise=dataclasses.replace(scn.schedule.noise, seed=scn.schedule.noise.seed + k))), "pi")
        for k in range(3)]
    ise, tv = tuning.run_metrics(scn, "pi", seeds=3)
    assert ise == float(np.median([o[0] for o in one])) and tv == float(np.median([o[1] for o in one]))
    assert tuning.run_metrics(scn, "pi") == one[0]  # the default: the scenario's own seed
    assert tuning.run_metrics(get_scenario("servo"), "pi", seeds=3) == tuning.run_metrics(get_scenario("servo"), "pi")
    with pytest.raises(ValueError, match=r"seeds = 0 is outside the allowed range \[1, 1000\]"):
        tuning.check_tune_request("cgmc_ase", ("servo",), 10, seeds=0)

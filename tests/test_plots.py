"""Matplotlib's backend: batchstill's figures keep one the user chose and take Agg otherwise;
the sweep's figures and the Gymnasium environment's render never touch pyplot.  Each case runs
in a new interpreter (the choice happens once, at import)."""

import os
import subprocess
import sys
import textwrap

import pytest
from support import patience

pytestmark = pytest.mark.system  # new interpreters with other backends


def _run(code: str, **env):
    e = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    e.update(env)
    p = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, env=e,
                       timeout=patience(300))
    assert p.returncode == 0, p.stderr
    return p.stdout


def test_with_nothing_chosen_batchstills_figures_use_agg():
    # the command line and a process without a screen: figures go to files
    assert _run("""
        import matplotlib
        import batchstill.plots
        print(matplotlib.get_backend().lower())
    """).strip() == "agg"


def test_a_backend_the_user_chose_is_kept_with_the_users_figures():
    # a script that shows figures (the examples' plt.show()) or a notebook: importing
    # batchstill's figures must not switch to Agg, which would close the user's figures
    out = _run("""
        import matplotlib.pyplot as plt
        plt.switch_backend("svg")
        mine = plt.figure()
        from batchstill.scenarios import get_scenario
        from batchstill.scenarios.runner import run_scenario
        outcome = run_scenario(get_scenario("fig2"))  # draws the paper's figure with pyplot
        print(plt.get_backend(), plt.fignum_exists(mine.number), len(outcome.figures) > 0)
    """)
    assert out.split() == ["svg", "True", "True"]
    assert _run("""
        import matplotlib
        import batchstill.plots
        print(matplotlib.get_backend())
    """, MPLBACKEND="svg").strip() == "svg"


@pytest.mark.parametrize("what", ["sweep_figure", "render"])
def test_the_sweep_figures_and_the_environments_render_leave_pyplot_alone(tmp_path, what):
    pytest.importorskip("gymnasium")
    code = f"""
        import matplotlib.pyplot as plt
        plt.switch_backend("svg")
        mine = plt.figure()
        if {what!r} == "render":
            import numpy as np
            from batchstill.envs import BatchDistillationEnv
            from batchstill.scenarios import get_scenario
            env = BatchDistillationEnv(get_scenario("fig8"), render_mode="rgb_array")
            env.reset()
            env.step([100.0])
            img = env.render()
            assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8 and img.std() > 0
        else:
            import pandas as pd
            from pathlib import Path
            from batchstill.io import save_figure
            from batchstill.sweep import METRICS, load_sweep, sweep_figure
            f = Path({str(tmp_path)!r}) / "s.toml"
            f.write_text('base = "fig8"\\nruns = 2\\n[parameters."column.murphree_efficiency"]\\n'
                         'distribution = "uniform"\\nlow = 0.6\\nhigh = 0.9\\n')
            sw = load_sweep(f)
            rows = [dict(run=r, controller=c, status="ok", **{{m: 1.0 + r for m in METRICS}},
                         **{{"column.murphree_efficiency": 0.7}}) for r in range(2) for c in sw.controllers]
            png = save_figure(Path({str(tmp_path)!r}) / "d.png", sweep_figure(pd.DataFrame(rows), sw))
            assert png.read_bytes()[:4] == b"\\x89PNG"
        print(plt.get_backend(), plt.get_fignums() == [mine.number])
    """
    assert _run(code).split() == ["svg", "True"]

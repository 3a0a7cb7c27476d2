"""The paper's sweep on Ray (`ism-lab reproduce`): every (layout x mode x seed) trained
with the trial config's team (4 robots in the paper) and evaluated with every team size,
plus the scripted baselines, each as one Ray task, mirrored into an output folder.

    config.py    what a sweep runs: the sweep YAML and the command line's changes to it
    plan.py      the tasks, and what the output folder already holds of each
    conditions.py  settings a trained policy is evaluated under again (a grid of them)
    trial.py     what one Ray task does, wherever it runs (files travel as bytes)
    cluster.py   a local Ray or an existing cluster; the machine, for the report
    progress.py  done / running / waiting and an ETA, for the status line
    driver.py    run the plan on Ray and mirror what comes back into the output folder

The report of the output folder is `ism_lab.report`.
"""

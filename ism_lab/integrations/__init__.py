"""ISM Lab inside other libraries (optional extras, imported only when used).

    benchmarl_task.py  a BenchMARL task (IsmLabTask: OPEN, SIMPLE_WALLS, OFFICE) over the
                       TorchRL env `ism_lab/env/torchrl_env.py`, and `mappo_experiment`:
                       BenchMARL's MAPPO with its own defaults, quiet (no loggers, no files
                       but its folder). Extra: pip install -e ".[benchmarl]"

The learning layer: they use the environment API (env/) and the data layer, nothing above.
"""

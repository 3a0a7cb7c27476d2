"""Interventions: what a person or a schedule changes while a team trains (`changes.py`),
and schedules of them as files (`schedule.py`). Between the environment and learning:
the trainer applies them (`rl/trainer.py`, `Trainer.apply`), the dashboard and
`ism-lab train --schedule` send them."""

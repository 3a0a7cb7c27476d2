"""The live experiment dashboard (`ism-lab serve`): a viser GUI over live worlds and
per-mode trainer processes.

Kept import-free on purpose: the trainer processes import
`ism_lab.dashboard.trainer_process`, and importing this package must not pull viser
into them.
"""

"""Physically grounded multi-person scenes with phones, written as DESIGN.md recording folders.

Entry points: :func:`training.sim.scene.simulate_scene` (one folder),
:func:`training.sim.dataset.make_dataset` (split data set), and ``python -m training.sim``.
"""

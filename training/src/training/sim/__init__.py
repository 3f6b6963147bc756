"""Physically grounded multi-person scenes with phones, written as recording folders (docs/contracts.md).

Entry points: :func:`training.sim.scene.simulate_scene` (one folder),
:func:`training.sim.dataset.make_dataset` (split data set), and ``python -m training.sim``.
"""

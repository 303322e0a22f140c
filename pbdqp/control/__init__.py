"""Reproducing a skill (paper VI): the imitation metric H and the controller's targets, the greedy
step controller (:func:`reproduce`), batched and compiled rollouts, and whole-horizon optimisation."""

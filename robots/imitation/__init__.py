"""PURE: goal-based imitation (seed 000): features, the goal model, imitation as search.

numpy only, no Django; scikit-learn-style estimators.
"""

"""PURE: goal-based imitation (seed 000): features, the goal model, imitation as search.

numpy only, no Django; scikit-learn-style estimators.

Modules
-------
features
    ``extract_features(grids)``: (N, 81) grids -> (N, 4, 529) colour-wise 1 x 1, 2 x 2 and
    3 x 3 shape-detector counts.
goal_model
    ``GoalModel(alpha, prune)``: P(c) prod_k P(p_k | c) P(f_k | p_k), fitted by smoothed
    maximum likelihood; exact marginals (``predict_proba``), missing-part prediction
    (``missing=``), the MPE (``mpe``) and a JSON round trip (``to_dict`` / ``from_dict``).
search
    ``difficulty``, ``visual_distance`` and ``rank(grids, "d" | "sd" | "vd", ...)``: which
    demonstration the robot should imitate.
synthetic
    ``make_demonstrations(n_per_class, random_state)``: SYNTHETIC labelled demonstrations
    standing in for crowd data in tests, the demo and the evaluation.
evaluate
    ``python -m robots.imitation.evaluate``: learning curves (class, parts, all four,
    missing part) over random 80/20 splits, printed and plotted.
"""

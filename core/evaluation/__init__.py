"""Evaluation of scene analogies (paper §4.1, supplement C.1, C.3-C.4).

``pairs``: procedurally generated, group-level and hard scene pairs with
pseudo ground truth; ``metrics``: PCP, bijectivity PCP, Chamfer accuracy;
``baselines``: rigid label matcher and scene graph matching;
``handcrafted``: the training-free 3D point feature field; ``report``: the
Table 1 layout, JSON and figures. ``python -m core.evaluate`` runs it all.
"""

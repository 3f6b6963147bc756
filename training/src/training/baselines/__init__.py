"""The paper's baselines (Table II), scored on the same test windows as the method.

1-4 hand-crafted matching (handcrafted.py), 5 orientation from image pairs by a small CNN trained
from scratch, 6 the IMU regressed to 2D flow (flow_regression.py).
"""

"""The "street" world: a second simulator written apart from the studio world, so that it is wrong in other ways.

Where the studio world (``training.sim``'s other modules) has a static dashcam, a gait built from a prescribed
pelvis vault, textured quad limbs on a paved square, four phone placements, a fixed attitude error and a detector
that hands over track ids, the street world has a vehicle that drives up and stops (with vibration and braking
pitch), a gait built from joint-angle curves whose pelvis height follows from the stance leg, shaded capsule bodies
with coats and bags on a street with cars, poles and benches under changing light, eight phone placements (a bag
swinging as a pendulum among them), Android-like sensors at 50–200 Hz whose gravity estimate comes from a
complementary filter, and a detector that reports boxes without ids (merged when people overlap, false positives on
street furniture), so our own tracker must link them. Everything it makes is simulated and labelled so.
"""

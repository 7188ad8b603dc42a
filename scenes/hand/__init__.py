"""A simulated demonstrating hand over the cube-stacking desk (seed 004, §3.1.1, §5).

:mod:`.hand_model` builds an articulated PyBullet hand (palm, wrist, five jointed fingers),
:mod:`.shapes` holds the joint angles of the seven hand shapes, :mod:`.desk` the desk, the
top camera and the two lighting conditions, :mod:`.dataset` renders labelled hand images
for training, :mod:`.demonstrator` scripts whole cube-stacking demonstrations.  All the
generator's difficulty constants live in :mod:`.difficulty`.
"""

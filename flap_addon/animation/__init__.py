"""A flight as the rig's motion: body poses sampled at the frame rate, as bone rotations."""

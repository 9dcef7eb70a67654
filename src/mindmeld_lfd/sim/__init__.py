"""Simulator layer: the car, the scenes, the cameras and the gymnasium environment.

The papers' domain (MIND MELD Sec. V-A): teach a car to drive to a large orange
ball while avoiding obstacles, from a front camera image plus the car's
kinematics; the action is the steering wheel position in [-540, 540] degrees.
"""

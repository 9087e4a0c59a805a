"""The bounded control laws.

The task, the damped pseudoinverse, saturation and SNS, the velocity-bounded kinematic law,
the torque-bounded dynamic law, and the safety filter after either.
"""

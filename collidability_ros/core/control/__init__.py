"""The redundancy controller.

Measure, law and safety filter composed per step, and what a control period does with the
controller node's latest inputs.
"""

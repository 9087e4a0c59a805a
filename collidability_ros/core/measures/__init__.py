"""The null-space terms.

The collidability measure, the conventional inverse-distance measure, manipulability, the
keep-out plane and self-collision.
"""

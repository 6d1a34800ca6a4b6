"""The space environment along a real orbit: time scales, orbits, and geomagnetic field models.

Generic numerics with no knowledge of the attitude loop; :mod:`robustmag.model.field` builds the
loop's field objects from these.
"""

"""What every domain of the method uses: error-message quoting and the one quaternion order.

Owns ``quoting`` (every error names the field and the value, cut to a bounded length) and
``rotations`` (quaternions x, y, z, w; rotation matrices; poses as 4×4 matrices).
Imports nothing of the package: it is the bottom of the method's order.
"""

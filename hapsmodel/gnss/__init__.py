"""GNSS foundations: WGS-84 geodesy, the GNSS system tags, satellite orbits from TLEs and the
nominal constellations, the LOS/NLOS pseudorange error models with their Fisher information, and the
FIM/PEB/GDOP kernels with the numpy references they are tested against.
"""

"""securezone: guaranteed secure zones for fleets of robots.

Implements Vencatasamy, Jaulin & Zerr, *Secure the zone from intruders with a
group of robots*: fleet control (section 2), the set-membership observer of
equation (2) with a guaranteed raster implementation (section 3), and the Bay of
Biscay illustration (section 4).
"""

import os as _os

# numba's OpenMP threads spin between parallel regions by default; on a small shared
# machine the spinning steals the cores from the work (measured 5-50x slower kernels).
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"

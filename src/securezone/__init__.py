"""securezone: guaranteed secure zones for fleets of robots.

Implements Vencatasamy, Jaulin & Zerr, *Secure the zone from intruders with a
group of robots*: fleet control (section 2), the set-membership observer of
equation (2) with a guaranteed raster implementation (section 3), and the Bay of
Biscay illustration (section 4).
"""

__version__ = "0.1.0"

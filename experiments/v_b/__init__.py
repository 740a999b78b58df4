"""Paper Sec. V-B: a hip primitive combined with two expert attractors (13-DoF planar robot)."""

"""Paper Sec. V-C: data efficiency of prioritised hand primitives (13-DoF planar robot)."""

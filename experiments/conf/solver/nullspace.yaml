name: nullspace # strict null-space hierarchy, in the order of nullspace_order
options:
  weighting: prior

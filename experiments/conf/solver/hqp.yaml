name: hqp       # strict hierarchical QP: hard limits, then each task in priority order, then the prior
options:
  backend: daqp

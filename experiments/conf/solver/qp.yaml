name: qp        # the same objective as a QP (paper Sec. IV); any qpsolvers backend
options:
  backend: daqp

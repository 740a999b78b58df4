name: bayesian  # closed-form Bayesian combination (paper Sec. III)
options:
  form: one_step

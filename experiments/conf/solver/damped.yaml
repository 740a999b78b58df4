name: damped    # "standard approach": task means, Sigma_q = I, Sigma_i = lam I (Sec. V-E)
options:
  lam: 0.01

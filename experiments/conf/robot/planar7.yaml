name: planar    # wbc.robots.get_robot(name, **options): the 7-link planar arm of Sec. V-A
options:
  n_links: 7

sea_simulator:
  ros__parameters: {}

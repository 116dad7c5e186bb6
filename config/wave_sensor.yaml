wave_sensor:
  ros__parameters: {}

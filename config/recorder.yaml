recorder:
  ros__parameters: {}

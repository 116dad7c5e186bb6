player:
  ros__parameters: {}

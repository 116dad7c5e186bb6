predictor:
  ros__parameters: {}
